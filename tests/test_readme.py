"""The Python examples of README.md run as written (in a scratch folder that sees data/synthetic)."""

import os
import re
import shutil

from conftest import ROOT

#: The first example's photo: a real one when the shared data is there, else a synthetic face.
PHOTOS = [ROOT.parent / "shared" / "data" / "lfpw" / "testset" / "image_0001.jpg",
          ROOT / "data" / "synthetic" / "test" / "face_0000.jpg"]


def test_readme_python_examples_run(tmp_path, monkeypatch):
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert len(blocks) >= 2
    os.symlink(ROOT / "data", tmp_path / "data")
    shutil.copy(next(p for p in PHOTOS if p.exists()), tmp_path / "photo.jpg")
    monkeypatch.chdir(tmp_path)                 # the examples write model.npz where they run
    namespace = {}
    for block in blocks:
        exec(compile(block, "README.md", "exec"), namespace)
    # what the examples promise
    assert namespace["found"].points.shape == (68, 2) and namespace["found"].status != "diverged"
    assert namespace["result"].points.shape == (68, 2)
    assert namespace["result"].error(namespace["truth"]) < 0.05
    assert namespace["ok"] and namespace["landmarks"][0].shape == (1, 68, 2)
    assert namespace["points"].shape == (68, 2)
