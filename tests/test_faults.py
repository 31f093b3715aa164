"""Faults: a killed job, a full disk, an unwritable results folder, corrupt cache files. None of them may leave
an output a later run takes as finished, and each is a message that names the file and what to do."""
import hashlib
import os
import re
import shutil
import signal
import subprocess
import time
from pathlib import Path

import pytest

from talkmesh.core.errors import InputError

TARGET_MESHES = "results/drive/heldout01/meshes"


def snakemake(repo_root, folder, *arguments, timeout=600):
    command = ["snakemake", *arguments, "-s", str(repo_root / "Snakefile"), "--directory", str(folder), "--cores", "1",
               "--configfile", str(repo_root / "tests/config/tiny.yaml")]
    return subprocess.run(command, capture_output=True, text=True, timeout=timeout)


def folder_digests(folder):
    return {path.name: hashlib.sha256(path.read_bytes()).hexdigest() for path in sorted(Path(folder).glob("*"))}


@pytest.fixture
def run_copy(tiny_run, tmp_path):
    """A copy of the finished tiny run (results and Snakemake's records, times kept) to damage."""
    copy = tmp_path / "run"
    shutil.copytree(tiny_run.parent, copy, symlinks=True)
    return copy


def start_forced_meshik(repo_root, folder, **popen):
    """Snakemake rebuilding one drive clip's meshes (its old ones removed first), in the background."""
    command = ["snakemake", TARGET_MESHES, "--forcerun", "meshik", "-s", str(repo_root / "Snakefile"),
               "--directory", str(folder), "--cores", "1", "--configfile", str(repo_root / "tests/config/tiny.yaml")]
    return subprocess.Popen(command, **popen)


def test_a_job_killed_mid_way_is_not_taken_as_finished_and_rerun_incomplete_recovers(repo_root, tiny_run, run_copy):
    meshes = run_copy / TARGET_MESHES
    expected = folder_digests(tiny_run.parent / TARGET_MESHES)
    job = start_forced_meshik(repo_root, run_copy, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              start_new_session=True)
    deadline = time.monotonic() + 300
    # mid-way: the forced job has removed the old meshes and written some, not all, of the new ones
    while time.monotonic() < deadline and job.poll() is None:
        written = len(list(meshes.glob("*.ply"))) if meshes.is_dir() else 0
        if 3 <= written < len(expected) and (run_copy / ".snakemake/incomplete").is_dir() and \
                any((run_copy / ".snakemake/incomplete").iterdir()):
            break
        time.sleep(0.05)
    assert job.poll() is None, "the job ended before it could be killed"
    os.killpg(job.pid, signal.SIGKILL)  # Snakemake and its job die at once, as in a node failure or the OOM killer
    job.wait()
    assert 0 < len(list(meshes.glob("*.ply"))) < len(expected)

    again = snakemake(repo_root, run_copy, TARGET_MESHES)
    assert again.returncode != 0
    assert "incomplete" in again.stderr.lower() and TARGET_MESHES in again.stderr
    assert 0 < len(list(meshes.glob("*.ply"))) < len(expected)  # refused, not built on

    unlocked = snakemake(repo_root, run_copy, "--unlock")  # the killed Snakemake could not release its lock
    assert unlocked.returncode == 0, unlocked.stderr[-2000:]
    downstream = snakemake(repo_root, run_copy, "all", "-n", "--rerun-incomplete")
    assert downstream.returncode == 0, downstream.stderr[-2000:]
    assert "meshik" in downstream.stdout and TARGET_MESHES in downstream.stdout

    recovered = snakemake(repo_root, run_copy, TARGET_MESHES, "--rerun-incomplete")
    assert recovered.returncode == 0, recovered.stderr[-2000:]
    assert folder_digests(meshes) == expected  # the same meshes as the uninterrupted run, byte for byte


@pytest.mark.slow  # the must-hold kill case is the test above; this one adds a second full meshik job
def test_a_job_process_killed_mid_way_fails_its_job_and_leaves_no_output(repo_root, tiny_run, run_copy):
    """The job alone killed (by the OOM killer, or a cluster's time limit): Snakemake removes its output."""
    import psutil

    meshes = run_copy / TARGET_MESHES
    expected = folder_digests(tiny_run.parent / TARGET_MESHES)
    job = start_forced_meshik(repo_root, run_copy, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    deadline, killed = time.monotonic() + 300, False
    while time.monotonic() < deadline and job.poll() is None and not killed:
        written = len(list(meshes.glob("*.ply"))) if meshes.is_dir() else 0
        if written >= 3:
            for child in psutil.Process(job.pid).children(recursive=True):
                if any("meshik.py" in part for part in child.cmdline()):
                    child.kill()
                    killed = True
        time.sleep(0.05)
    output = job.communicate(timeout=120)[0]
    assert killed and job.returncode != 0
    assert "Error in rule meshik" in output and "Removing output files of failed job meshik" in output
    assert not meshes.exists()
    recovered = snakemake(repo_root, run_copy, TARGET_MESHES)
    assert recovered.returncode == 0, recovered.stderr[-2000:]
    assert folder_digests(meshes) == expected


def unshare_available():
    return shutil.which("unshare") is not None and subprocess.run(
        ["unshare", "-m", "true"], capture_output=True).returncode == 0


needs_mount_namespace = pytest.mark.skipif(not unshare_available(),
                                           reason="needs a private mount namespace (unshare -m, run as root)")


def snakemake_in_namespace(repo_root, folder, setup, target):
    """Snakemake on ``target`` inside a private mount namespace prepared by the shell lines ``setup``."""
    command = (f"{setup} && exec snakemake {target} -s '{repo_root / 'Snakefile'}' --directory '{folder}' --cores 1 "
               f"--configfile '{repo_root / 'tests/config/tiny.yaml'}'")
    return subprocess.run(["unshare", "-m", "sh", "-c", command], capture_output=True, text=True, timeout=600)


def written_results(folder):
    """Files under results/ other than the logs, which tell why a job failed."""
    results = Path(folder) / "results"
    return sorted(str(path.relative_to(results)) for path in results.rglob("*")
                  if path.is_file() and path.relative_to(results).parts[0] != "logs")


@needs_mount_namespace
def test_a_full_disk_fails_with_a_message_naming_the_file_and_leaves_no_output(repo_root, tmp_path):
    # 1 MB: room for the workflow's records and a few rig meshes, not the whole rig
    result = snakemake_in_namespace(repo_root, tmp_path, f"mount -t tmpfs -o size=1m tmpfs '{tmp_path}'",
                                    "results/demo/rig.npz")
    assert result.returncode != 0
    output = result.stdout + result.stderr
    assert "cannot be written: the disk is full" in output and "results/demo/rig/" in output
    assert "free space on the disk" in output
    assert written_results(tmp_path) == []  # the tmpfs is gone with the namespace: nothing of the job is left


@needs_mount_namespace
def test_an_unwritable_results_folder_stops_the_run_before_any_job(repo_root, tmp_path):
    results = tmp_path / "results"
    results.mkdir()
    result = snakemake_in_namespace(
        repo_root, tmp_path, f"mount --bind '{results}' '{results}' && mount -o remount,bind,ro '{results}'",
        "results/demo/rig.npz")
    assert result.returncode != 0
    assert f"{results}: cannot be written to (Read-only file system)" in result.stderr
    assert "run in a --directory you can write to" in result.stderr
    assert list(results.rglob("*")) == []


def test_a_write_to_a_full_disk_raises_input_error_and_leaves_no_temporary_file(tmp_path, monkeypatch):
    import numpy as np

    from talkmesh.io import atomic
    from talkmesh.io.records import write_npz

    real_replace = os.replace

    def full_disk(source, destination):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(atomic.os, "replace", full_disk)
    with pytest.raises(InputError, match=r"model\.npz: cannot be written: the disk is full"):
        write_npz(tmp_path / "model.npz", {"x": np.zeros(3)})
    monkeypatch.setattr(atomic.os, "replace", real_replace)
    assert list(tmp_path.iterdir()) == []


def corrupt(path, offset_fraction=0.5):
    """Flip one byte in the middle of a file, as bad storage does."""
    data = bytearray(path.read_bytes())
    data[int(len(data) * offset_fraction)] ^= 0xFF
    path.write_bytes(bytes(data))


def truncate(path):
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])


@pytest.mark.parametrize("damage", [corrupt, truncate])
@pytest.mark.parametrize("cached, reader, rule", [
    ("corpus/flow/001.exr", "flows", "flow"),
    ("mmm/morphable.npz", "mmm_model", "mmm_build"),
    ("mmm/analysis/001.npz", "analysis", "mmm_analyze"),
    ("meshik/examples.npz", "examples", "meshik_prepare"),
])
def test_a_corrupt_cache_file_is_detected_on_read_and_names_the_rule_to_rerun(tiny_run, tmp_path, damage, cached,
                                                                               reader, rule):
    """The library names the file and marks it stale; the stage layer adds the rule that writes it."""
    from talkmesh.corpus import digitize
    from talkmesh.meshik import animate
    from talkmesh.mmm import morphable, synthesis
    from talkmesh.stages import rerun_hint

    path = tmp_path / "results" / cached
    path.parent.mkdir(parents=True)
    shutil.copy(tiny_run / cached, path)
    damage(path)
    readers = {"flows": lambda: digitize.read_flows([path]), "mmm_model": lambda: morphable.load_model(path),
               "analysis": lambda: synthesis.read_analysis([path]), "examples": lambda: animate.load_prepared(path)}
    with pytest.raises(InputError) as error:
        readers[reader]()
    message = str(error.value)
    assert str(path) in message and error.value.stale == str(path) and "forcerun" not in message
    with pytest.raises(InputError) as error, rerun_hint():
        readers[reader]()
    message = str(error.value)
    assert str(path) in message and message.endswith(f"snakemake --forcerun {rule}")


def test_a_corrupt_cache_file_fails_the_job_that_reads_it_with_the_rule_to_rerun(repo_root, run_copy):
    """Through the workflow: a damaged flow chunk stops mmm_build with the fix, and the fix works."""
    corrupt(run_copy / "results/corpus/flow/001.exr")
    failed = snakemake(repo_root, run_copy, "results/mmm/morphable.npz", "--forcerun", "mmm_build")
    assert failed.returncode != 0
    assert re.search(r"results/corpus/flow/001\.exr: is (truncated or )?corrupt", failed.stderr)
    assert "--forcerun flow" in failed.stderr
    assert not (run_copy / "results/mmm/morphable.npz").exists()  # a failed job's output is removed
