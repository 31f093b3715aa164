"""Ready to scale: every job a separate process on a shared filesystem (the cluster-generic executor with a
local submit script) gives the same bytes as the local run, every rule declares what it needs, and the
cluster profiles are valid."""
import hashlib
import re
import subprocess
from pathlib import Path

import pytest

# What a run writes about the run itself, not its results: the job logs, the per-job benchmark files, and the
# report's figure drawn from those timings.
NOT_RESULTS = ("logs", "benchmarks", "report/benchmarks.png")


def result_digests(results):
    """SHA-256 of every result file under ``results``, by path relative to it."""
    digests = {}
    for path in sorted(results.rglob("*")):
        relative = path.relative_to(results)
        if path.is_file() and relative.parts[0] not in NOT_RESULTS and str(relative) not in NOT_RESULTS:
            digests[str(relative)] = hashlib.sha256(path.read_bytes()).hexdigest()
    return digests


# cluster_run (the tiny preset through profiles/local-cluster, started as the session starts) is in conftest.py


def test_the_cluster_executor_ran_every_job_as_its_own_process(cluster_run):
    folder, output = cluster_run
    submitted = re.findall(r"Submitted job (\d+) with external jobid '(\d+\.\d+)'", output)
    job_logs = sorted((folder / ".snakemake/cluster-logs").glob("snakejob.*.out"))
    assert len(submitted) >= 70  # the tiny preset has about 80 jobs, all but `all` submitted
    assert len({process for _, process in submitted}) == len(submitted)  # one process each (pid and start time)
    assert len(job_logs) == len(submitted)
    assert all("Finished jobid" in path.read_text() or "Nothing to be done" in path.read_text() for path in job_logs)


def test_two_runs_one_local_one_on_the_cluster_executor_give_identical_bytes(tiny_run, cluster_run):
    """Reproducibility: meshes, models, flows, videos, alignments and metrics, byte for byte."""
    local, cluster = result_digests(tiny_run), result_digests(cluster_run[0] / "results")
    assert sorted(local) == sorted(cluster)
    kinds = {Path(name).suffix for name in local}
    assert {".ply", ".npz", ".json", ".exr", ".mkv", ".mp4", ".TextGrid", ".usdc", ".glb", ".csv"} <= kinds
    assert len([name for name in local if name.endswith(".ply")]) > 100
    differing = sorted(name for name in local if local[name] != cluster[name])
    assert differing == []


def rule_blocks(repo_root):
    """(file name, rule name, body text) of every rule in workflow/rules/*.smk and the Snakefile."""
    for path in [repo_root / "Snakefile", *sorted((repo_root / "workflow/rules").glob("*.smk"))]:
        text = path.read_text()
        starts = [match for match in re.finditer(r"^rule (\w+):", text, flags=re.MULTILINE)]
        for match, following in zip(starts, starts[1:] + [None]):
            yield path.name, match.group(1), text[match.start():following.start() if following else len(text)]


def test_every_rule_that_runs_a_job_declares_threads_memory_log_and_benchmark(repo_root):
    jobs = 0
    for file, rule, body in rule_blocks(repo_root):
        if not re.search(r"^\s+(script|shell|run|notebook|wrapper):", body, flags=re.MULTILINE):
            continue  # a target rule such as `all` or `demo`: no job of its own
        jobs += 1
        for directive in ("threads:", "resources:", "mem_mb=", "log:", "benchmark:"):
            assert directive in body, f"{file}: rule {rule} has no {directive}"
    assert jobs >= 25


def test_every_planned_job_carries_its_memory_to_the_scheduler(repo_root, tmp_path):
    """What a cluster executor reads: mem_mb on every job of a fresh run, none above the machine."""
    result = subprocess.run(["snakemake", "all", "-n", "-s", str(repo_root / "Snakefile"), "--directory", str(tmp_path),
                             "--cores", "2", "--configfile", str(repo_root / "tests/config/tiny.yaml")],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stderr[-2000:]
    jobs = re.split(r"\n(?=(?:local)?rule \w+:)", result.stdout)[1:]
    jobs = [job for job in jobs if not job.startswith(("rule all:", "localrule all:", "rule demo:", "localrule demo:"))]
    assert len(jobs) >= 70
    memory = [re.search(r"mem_mb=(\d+)", job) for job in jobs]
    assert all(memory), [job.splitlines()[0] for job, found in zip(jobs, memory) if not found]
    assert max(int(found.group(1)) for found in memory) <= 16000


@pytest.mark.parametrize("profile", ["slurm", "local-cluster"])
def test_the_cluster_profiles_plan_the_tiny_preset(repo_root, tmp_path, profile):
    """A dry run through each profile: the executor plugin loads and the profile's keys are valid options."""
    if profile == "slurm":
        pytest.importorskip("snakemake_executor_plugin_slurm", reason="the slurm extra is not installed")
    result = subprocess.run(["snakemake", "all", "-n", "-s", str(repo_root / "Snakefile"), "--directory", str(tmp_path),
                             "--profile", str(repo_root / "profiles" / profile),
                             "--configfile", str(repo_root / "tests/config/tiny.yaml")],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stderr[-2000:]
    assert "total" in result.stdout and not (tmp_path / "results").exists()
