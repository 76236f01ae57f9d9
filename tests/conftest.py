import os
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = Path(os.environ.get("AAM_SHARED_DATA", ROOT.parent / "shared" / "data"))
SYNTHETIC = ROOT / "data" / "synthetic"


def shared_path(*parts):
    """A path under ../shared/data, or skip the test with a message when absent."""
    path = SHARED_DATA.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"real data not found at {path} (set AAM_SHARED_DATA to its folder)")
    return path


@pytest.fixture(scope="session")
def train():
    """The bundled synthetic training faces (60)."""
    import aam

    return aam.load_dataset(SYNTHETIC / "train")


@pytest.fixture(scope="session")
def test_set():
    """The bundled synthetic test faces (20)."""
    import aam

    return aam.load_dataset(SYNTHETIC / "test")


@pytest.fixture(scope="session")
def imm_shapes():
    """All 240 IMM shapes in pixels, keyed by image name, sorted."""
    import aam

    folder = shared_path("imm_face_db")
    files = sorted(folder.glob("*.asf"))
    return {f.with_suffix(".jpg").name: aam.read_asf(f, image_size=(640, 480)) for f in files}


def imm_person(name):
    return int(name.split("-")[0])


@pytest.fixture(scope="session")
def rng():
    return np.random.default_rng(12345)
