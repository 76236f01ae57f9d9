"""``aam annotate IMAGES_DIR``: the landmark annotation tool (a local web page).

The tool's code and page live in ``tools/annotate/`` of the source tree.
An installed ``aam`` carries them as the sub-package ``aam._annotate``
(setup.cfg maps it onto ``tools/annotate``); a source checkout or an
editable install without that mapping finds ``tools/annotate/server.py``
next to the ``aam`` folder.  No top-level ``tools`` package is installed.

Hook it into ``aam`` with::

    from . import annotate_cli
    annotate_cli.add_parser(sub)

or run it alone: ``python -m aam.annotate_cli IMAGES_DIR``.

Examples
--------
>>> import argparse
>>> parser = argparse.ArgumentParser(prog="aam")
>>> _ = add_parser(parser.add_subparsers(dest="command"))
>>> args = parser.parse_args(["annotate", "photos", "--port", "0"])
>>> args.func is run, args.images_dir, args.port
(True, 'photos', 0)
>>> server_module().__name__
'aam._annotate.server'
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import os
import sys
from collections.abc import Sequence
from types import ModuleType

from .errors import AAMError, ParameterError

__all__ = ["add_parser", "run", "main", "server_module"]

_MODULE_NAME = "aam._annotate.server"


def server_module() -> ModuleType:
    """The annotation server module: the installed ``aam._annotate.server`` or the checkout's.

    Raises
    ------
    AAMError
        When neither is there (an install that left the package data out).
    """
    if _MODULE_NAME in sys.modules:
        return sys.modules[_MODULE_NAME]
    try:
        return importlib.import_module(_MODULE_NAME)
    except ImportError:
        pass
    checkout = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                            "tools", "annotate", "server.py")
    if not os.path.isfile(checkout):
        raise AAMError("the annotation tool is not installed with this aam (no aam._annotate and no "
                       f"{checkout}); reinstall aam from its source tree")
    spec = importlib.util.spec_from_file_location(_MODULE_NAME, checkout)
    module = importlib.util.module_from_spec(spec)
    sys.modules[_MODULE_NAME] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[_MODULE_NAME]
        raise
    return module


def _port(text: str) -> int:
    """An argparse type: a TCP port, 0 .. 65535 (the message names --port)."""
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a port number, got {text!r}") from None
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"expected a port 0 .. 65535, got {port}")
    return port


def _add_arguments(p):
    """Add the command's arguments to parser `p`; returns it."""
    p.add_argument("images_dir", help="folder of images; .pts files are written next to them")
    p.add_argument("--template", metavar="FILE.pts|MODEL.npz|face68",
                   help="the points to place (a .pts file) or a trained model, a file or a bundled one by name (its mean shape, contours and "
                        "'propose'); default: the point count of the folder's .pts files, else the 68-point "
                        "iBUG markup")
    p.add_argument("--port", type=_port, default=8765, help="port on 127.0.0.1 (0 picks a free one; default 8765)")
    p.add_argument("--open", action="store_true", help="also open the page in the default browser")
    p.add_argument("--verbose", action="store_true", help="log every request")
    return p


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``annotate`` command to the ``aam`` command's subparsers; returns its parser.

    The parsed arguments' ``func`` is :func:`run`.
    """
    p = subparsers.add_parser(
        "annotate", help="annotate landmarks of a folder of images in a local web page",
        description="Serve a landmark annotation page for IMAGES_DIR on http://127.0.0.1:PORT/ and write "
                    "<image>.pts (1-based) and <image>.annotate.json (occlusion flags) next to the images.")
    _add_arguments(p)
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run the server for parsed `args` until Ctrl+C; the exit status.

    Raises
    ------
    AAMError
        For a bad folder, template or port (:class:`~aam.errors.ParameterError`
        for the port), or when the server cannot listen.
    """
    if args.port is not None and not 0 <= args.port <= 65535:
        raise ParameterError(f"--port {args.port}: expected 0 .. 65535")
    if not os.path.isdir(args.images_dir):
        raise ParameterError(f"{args.images_dir}: not a folder" if os.path.exists(args.images_dir)
                             else f"{args.images_dir}: no such folder")
    return server_module().run(args)


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m aam.annotate_cli IMAGES_DIR [...]``: the exit status (2 and one line on stderr for an error).

    Examples
    --------
    >>> main(["no/such/folder", "--port", "0"])          # stderr: aam annotate: error: no/such/folder: no such folder
    2
    """
    args = _add_arguments(argparse.ArgumentParser(prog="aam annotate")).parse_args(argv)
    try:
        return run(args)
    except AAMError as exc:
        print(f"aam annotate: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"aam annotate: error: {exc.filename + ': ' if exc.filename else ''}{exc.strerror or exc}",
              file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
