"""The landmark annotation tool of `aam`: a local web page and its small server.

Installed as the package data sub-package ``aam._annotate`` (see
``aam/annotate_cli.py``, which also finds it in a source checkout); run it
with ``aam annotate IMAGES_DIR``.  ``server.py`` is the server, ``static/``
the page (plain HTML, JavaScript and CSS, no build step).
"""
