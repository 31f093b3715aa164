"""Shared fixtures: the demo rig (built once), the repository root, the real data folder when present, and one
local run of the workflow on the tiny preset that several test modules read."""
import os
import subprocess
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


@pytest.fixture(scope="session")
def tiny_run(repo_root, tmp_path_factory):
    """The whole workflow on the tiny preset, run locally once per session: its results/ folder.

    Tests only read it (or dry-run on it); a test that damages a run works on a copy. While developing,
    TALKMESH_TINY_RUN may name the folder of a finished tiny run (of the same code) to use instead.
    """
    if os.environ.get("TALKMESH_TINY_RUN"):
        return Path(os.environ["TALKMESH_TINY_RUN"]) / "results"
    folder = tmp_path_factory.mktemp("tiny")
    command = ["snakemake", "all", "-s", str(repo_root / "Snakefile"), "--directory", str(folder), "--cores", "2",
               "--configfile", str(repo_root / "tests/config/tiny.yaml")]
    # minutes on an idle machine; the generous limit is for a machine shared with other work
    result = subprocess.run(command, capture_output=True, text=True, timeout=3600)
    assert result.returncode == 0, result.stderr[-3000:]
    return folder / "results"
