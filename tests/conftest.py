"""Shared fixtures: the demo rig (built once), the repository root, the real data folder when present, and the two
runs of the workflow on the tiny preset that several test modules read: one local, one with every job a separate
process (the cluster-generic executor).

Both runs start in the background as the session starts, and the tests that read them run after all the others,
so the runs overlap the many single-threaded tests instead of following them (the machine has 2 cores). The
cluster run is niced: it takes the cycles the local run and the tests leave idle. Niceness only ranks processes
of one session (Linux puts each session in a scheduler autogroup of its own), so the runs stay in the session of
pytest and profiles/local-cluster/submit.sh starts each job in a process group of its own, not a new session.
"""
import os
import signal
import subprocess
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "tests/config/tiny.yaml"
CLUSTER_PROFILE = ROOT / "profiles/local-cluster"
WORKFLOW_RUNS = ("tiny_run", "cluster_run")  # the fixtures below, in the order their tests run
# the tiny preset's held-out sentences (and the drive videos of their true renders): heldout01, heldout02, ...
HELD_OUT = [f"heldout{number:02d}" for number in range(1, yaml.safe_load(TINY.read_text())["demo"]["held_out"] + 1)]


# What a test skips with when the real data is not there. Under CI (the CI environment variable set) that is the
# only skip that passes: any other means an install step is missing, which .ci/run must not leave out.
NO_DATA = "no real data"


def data_folder():
    """Where the real data is looked for: TALKMESH_DATA, default ../shared/data beside the repository."""
    return Path(os.environ.get("TALKMESH_DATA", ROOT.parent / "shared" / "data"))


def data_root():
    """The real data folder, or None when it is not there."""
    return data_folder() if data_folder().is_dir() else None


def real_data(*parts):
    """The path ``parts`` in the real data folder. The test skips when the folder is not there at all, and fails
    when the folder is there without this path: an incomplete copy of the data is not absent data."""
    root = data_root()
    if root is None:
        pytest.skip(f"{NO_DATA}: {data_folder()} is not there (set TALKMESH_DATA)")
    path = root.joinpath(*parts)
    if not path.exists():
        pytest.fail(f"{path} is not there: the real data in {root} is incomplete")
    return path


def _ci_refuses(report):
    """Under CI, a skip becomes a failure that gives its reason, unless the real data is not there and the skip
    says that is why."""
    if not (os.environ.get("CI") and report.skipped) or hasattr(report, "wasxfail"):
        return
    reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else str(report.longrepr)
    if data_root() is None and (NO_DATA in reason or "TALKMESH_DATA" in reason):
        return
    report.outcome = "failed"
    report.longrepr = f"CI allows no skip but for absent real data, and this one says: {reason}"


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(item, call):
    report = yield
    _ci_refuses(report)
    return report


@pytest.hookimpl(wrapper=True)
def pytest_make_collect_report(collector):
    report = yield
    _ci_refuses(report)  # a module that skips as a whole (pytest.importorskip at its top)
    return report


def workflow_command(folder, *options):
    """``snakemake all`` on the tiny preset in ``folder``, with ``options`` (cores, or a profile)."""
    return ["snakemake", "all", "-s", str(ROOT / "Snakefile"), "--directory", str(folder), *options,
            "--configfile", str(TINY)]


class BackgroundRun:
    """A workflow run in its own process group, its output (stdout and stderr) in ``<folder>.log``."""

    def __init__(self, folder, command, niceness=0):
        self.folder = Path(folder)
        self.log = self.folder.with_name(self.folder.name + ".log")
        with self.log.open("w") as stream:
            self.process = subprocess.Popen(["nice", "-n", str(niceness), *command] if niceness else command,
                                            stdout=stream, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                            process_group=0)  # in the session of pytest: see the module docstring

    def finish(self, timeout=3600):
        """The run's (return code, output) once it has ended; a run past ``timeout`` seconds is stopped.
        Minutes on an idle machine; the generous limit is for a machine shared with other work."""
        try:
            code = self.process.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.stop()
            raise
        return code, self.log.read_text()

    def stop(self):
        """End a run still going (an interrupted session): Snakemake and its local jobs."""
        if self.process.poll() is None:
            os.killpg(self.process.pid, signal.SIGTERM)
            try:
                self.process.wait(timeout=60)
            except subprocess.TimeoutExpired:
                os.killpg(self.process.pid, signal.SIGKILL)
                self.process.wait()


def uses(item, fixture):
    """Whether the test ``item`` needs ``fixture`` (directly or through another fixture)."""
    return fixture in getattr(item, "fixturenames", ())


def pytest_collection_modifyitems(session, config, items):
    """Tests that read a workflow run go last (the cluster run's last of all), in their own order, so the runs
    have the rest of the session to get done."""
    items.sort(key=lambda item: max((rank + 1 for rank, fixture in enumerate(WORKFLOW_RUNS) if uses(item, fixture)),
                                    default=0))


@pytest.fixture(scope="session")
def rig():
    from talkmesh.studio.rig import build_rig

    return build_rig(0)


@pytest.fixture(scope="session")
def repo_root():
    return ROOT


class WorkflowRuns:
    """The session's runs, each started once: "local" (``--cores 2``) and "cluster" (the local-cluster profile,
    niced)."""

    KINDS = {"local": ("tiny", ("--cores", "2"), 0), "cluster": ("cluster", ("--profile", str(CLUSTER_PROFILE)), 10)}

    def __init__(self, tmp_path_factory):
        self.tmp_path_factory, self.runs = tmp_path_factory, {}

    def start(self, kind):
        if kind not in self.runs:
            name, options, niceness = self.KINDS[kind]
            folder = self.tmp_path_factory.mktemp(name)
            self.runs[kind] = BackgroundRun(folder, workflow_command(folder, *options), niceness)
        return self.runs[kind]

    def finished(self, kind):
        """The run's folder and its Snakemake output once it has ended (started now if it was not), which it
        must have done without error."""
        run = self.start(kind)
        code, output = run.finish()
        assert code == 0, output[-3000:]
        return run.folder, output

    def stop(self):
        for run in self.runs.values():
            run.stop()


@pytest.fixture(scope="session", autouse=True)
def workflow_runs(request, tmp_path_factory):
    """The runs the selected tests read, started as the session starts.

    While developing, TALKMESH_TINY_RUN may name the folder of a finished tiny run (of the same code) to use
    instead of the local run.
    """
    runs = WorkflowRuns(tmp_path_factory)
    if any(uses(item, "tiny_run") for item in request.session.items) and not os.environ.get("TALKMESH_TINY_RUN"):
        runs.start("local")
    if any(uses(item, "cluster_run") for item in request.session.items):
        runs.start("cluster")
    yield runs
    runs.stop()


@pytest.fixture(scope="session")
def tiny_run(workflow_runs):
    """The whole workflow on the tiny preset, run locally once per session: its results/ folder.

    Tests only read it (or dry-run on it); a test that damages a run works on a copy.
    """
    if os.environ.get("TALKMESH_TINY_RUN"):
        return Path(os.environ["TALKMESH_TINY_RUN"]) / "results"
    return workflow_runs.finished("local")[0] / "results"


@pytest.fixture(scope="session")
def cluster_run(workflow_runs):
    """The tiny preset through `--executor cluster-generic` (profiles/local-cluster): each job submitted by its
    submit.sh as its own detached process, the executor learning of its end from marker files on the shared
    folder. The run's folder and its Snakemake output."""
    return workflow_runs.finished("cluster")
