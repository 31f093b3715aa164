"""Shared fixtures: the demo rig (built once), the repository root, and the real data folder when present."""
import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def data_root():
    """The real data folder (TALKMESH_DATA, default ../shared/data), or None when it is not there."""
    folder = Path(os.environ.get("TALKMESH_DATA", ROOT.parent / "shared" / "data"))
    return folder if folder.is_dir() else None


@pytest.fixture(scope="session")
def rig():
    from talkmesh.studio.rig import build_rig

    return build_rig(0)


@pytest.fixture(scope="session")
def repo_root():
    return ROOT
