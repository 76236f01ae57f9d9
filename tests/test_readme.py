"""The Python examples of README.md run as written (in a scratch folder that sees data/synthetic)."""

import os
import re

from conftest import ROOT


def test_readme_python_examples_run(tmp_path, monkeypatch):
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert len(blocks) >= 2
    os.symlink(ROOT / "data", tmp_path / "data")
    monkeypatch.chdir(tmp_path)                 # the examples write model.npz where they run
    namespace = {}
    for block in blocks:
        exec(compile(block, "README.md", "exec"), namespace)
    # what the examples promise
    assert namespace["result"].points.shape == (68, 2)
    assert namespace["result"].error(namespace["truth"]) < 0.05
    assert namespace["ok"] and namespace["landmarks"][0].shape == (1, 68, 2)
    assert namespace["points"].shape == (68, 2)
