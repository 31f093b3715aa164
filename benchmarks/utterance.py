"""One more line of speech from a finished run: `talkmesh animate` as a whole process, its warm function, and the
workflow making the same deliverables for a new utterance.

    python -m benchmarks.run utterance                        # the model of this checkout's finished run (results/)
    python -m benchmarks.run utterance -- --run /path/to/run  # another finished run's folder (its results/ is read)
    python benchmarks/utterance.py --run /path/to/run --only command --repeats 5

The clip is LibriSpeech's 11.7 s 2412-153948-0000.flac (TALKMESH_DATA/speech/lhotse, transcript in
TRANSCRIPTS.tsv), with and without its transcript. Figures: wall time, real-time factor (wall over the speech's
length) and peak memory, per step, each the median of ``--repeats`` runs, with the 1-minute load average read
before each measure (2 cores shared: a load above 2 means the figures are slowed by others). Written to
results/benchmarks/utterance.json. The run folder is never written to: the command reads a copy of the model's
four files, and the workflow runs in a copy whose old files are hard links (writers replace files, never write
into them), planned with ``--rerun-triggers mtime`` so that only the new utterance's jobs run.
"""
import argparse
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPOSITORY = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPOSITORY))

from benchmarks.common import write_result  # noqa: E402

CLIP = "lhotse/2412-153948-0000.flac"


def data_folder():
    return Path(os.environ.get("TALKMESH_DATA", REPOSITORY.parent / "shared" / "data"))


def clip_and_transcript():
    speech = data_folder() / "speech"
    with open(speech / "TRANSCRIPTS.tsv", encoding="utf-8") as table:
        rows = [line.rstrip("\n").split("\t") for line in table]
    header = rows[0]
    row = next(row for row in rows[1:] if row[0] == CLIP)
    return speech / CLIP, row[header.index("transcript")], float(row[header.index("duration_s")])


def load_average():
    return round(os.getloadavg()[0], 2)


def timed_process(arguments, cwd=None):
    """Wall time (s) and peak resident memory (MB) of a command run from the shell, and its output."""
    started = time.perf_counter()
    result = subprocess.run(["/usr/bin/time", "-f", "TIME_MAXRSS_KB %M", *arguments], capture_output=True, text=True,
                            cwd=cwd, check=False)
    wall_s = time.perf_counter() - started
    if result.returncode != 0:
        raise SystemExit(f"{' '.join(map(str, arguments))} failed:\n{result.stderr[-3000:]}")
    peak_kb = int(re.findall(r"TIME_MAXRSS_KB (\d+)", result.stderr)[-1])
    return wall_s, peak_kb / 1024, result.stdout


def median_of(runs):
    """Each figure's median over runs (dicts of numbers, or of dicts of numbers)."""
    keys = runs[0].keys()
    return {key: median_of([run[key] for run in runs]) if isinstance(runs[0][key], dict)
            else round(statistics.median(run[key] for run in runs), 4) for key in keys}


def copy_model(run, folder):
    from talkmesh.cli.animate import MODEL_FILES

    for name in MODEL_FILES.values():
        (folder / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(run / "results" / name, folder / name)
    return folder


_STEPS = r"""
import json, sys, time
started = time.perf_counter()
from talkmesh.cli.animate import animate_utterance, load_model
from talkmesh.corpus.align import load_decoders
imported = time.perf_counter()
model = load_model(sys.argv[1])
loaded = time.perf_counter()
transcript = sys.argv[4] if len(sys.argv) > 4 else None
load_decoders(recognition=transcript is None)
decoders = time.perf_counter()
result = animate_utterance(model, sys.argv[2], sys.argv[3], transcript=transcript)
print(json.dumps({"import": imported - started, "load_model": loaded - imported, "load_decoders": decoders - loaded,
                  **result["seconds"]}))
"""


def command_figures(model, audio, transcript, duration_s, work, repeats):
    """The command from the shell (whole process), and the same steps timed inside one process."""
    figures = {}
    for label, words in (("with_transcript", transcript), ("without_transcript", None)):
        runs = []
        for repeat in range(repeats):
            out = work / f"command_{label}_{repeat}"
            arguments = [sys.executable, "-m", "talkmesh.cli.main", "animate", str(model), str(audio), "-o", str(out),
                         "--quiet"] + (["--transcript", words] if words else [])
            load = load_average()
            wall_s, peak_mb, _ = timed_process(arguments)
            _, _, steps = timed_process([sys.executable, "-c", _STEPS, str(model), str(audio), str(out) + "_steps"]
                                        + ([words] if words else []))
            runs.append({"wall_s": wall_s, "real_time_factor": wall_s / duration_s, "peak_memory_mb": peak_mb,
                         "load_average_1min": load, "steps_s": json.loads(steps)})
        figures[label] = median_of(runs)
        print(f"command, whole process, {label}: {figures[label]['wall_s']:.2f} s, real-time factor "
              f"{figures[label]['real_time_factor']:.3f}, {figures[label]['peak_memory_mb']:.0f} MB "
              f"(load {figures[label]['load_average_1min']})", flush=True)
    return figures


def warm_figures(model_folder, audio, transcript, duration_s, work, repeats):
    """The function with the model and the aligner loaded: what each more line costs in a batch."""
    from talkmesh.cli.animate import animate_utterance, load_model
    from talkmesh.corpus.align import load_decoders

    model = load_model(model_folder)
    load_decoders()
    figures = {}
    for label, words in (("with_transcript", transcript), ("without_transcript", None)):
        animate_utterance(model, audio, work / f"warm_{label}_first", transcript=words)  # numba, page cache
        runs = []
        for repeat in range(repeats):
            load = load_average()
            seconds = animate_utterance(model, audio, work / f"warm_{label}_{repeat}", transcript=words)["seconds"]
            runs.append({"wall_s": seconds["total"], "real_time_factor": seconds["total"] / duration_s,
                         "load_average_1min": load, "steps_s": seconds})
        figures[label] = median_of(runs)
        print(f"warm function, {label}: {figures[label]['wall_s']:.3f} s, real-time factor "
              f"{figures[label]['real_time_factor']:.4f} (load {figures[label]['load_average_1min']})", flush=True)
    return figures


def workflow_copy(run, folder):
    """A copy of a finished run to add utterances to: results/ hard-linked, the rest copied."""
    shutil.copytree(run / "results", folder / "results", copy_function=os.link)
    if (run / ".snakemake").is_dir():
        shutil.copytree(run / ".snakemake", folder / ".snakemake", symlinks=True,
                        ignore=shutil.ignore_patterns("locks", "incomplete", "log"))
    return folder


def workflow_figures(run, audio, transcript, duration_s, work, repeats):
    """snakemake for a new utterance's animation.glb, arkit.csv and animation.usdc in a finished run."""
    folder = workflow_copy(run, work / "run")
    config = work / "utterances.yaml"
    config.write_text(json.dumps({"utterances": {"with_transcript": {"audio": str(audio), "transcript": transcript},
                                                 "without_transcript": {"audio": str(audio), "transcript": None}}}))
    figures = {}
    expected = {"align_utterance", "speech_meshes", "export_glb", "export_arkit_csv", "export_usd"}
    for label in ("with_transcript", "without_transcript"):
        targets = [f"results/speech/{label}/{name}" for name in ("animation.glb", "arkit.csv", "animation.usdc")]
        command = ["snakemake", *targets, "--cores", "2", "--rerun-triggers", "mtime", "-s",
                   str(REPOSITORY / "Snakefile"), "--configfile", str(REPOSITORY / "config.yaml"), str(config)]
        plan = subprocess.run(command + ["--dry-run", "--quiet", "rules"], capture_output=True, text=True, cwd=folder,
                              check=False)
        planned = set(re.findall(r"^(\w+)\s+\d+$", plan.stdout, flags=re.MULTILINE)) - {"total"}
        if plan.returncode != 0 or planned != expected:
            raise SystemExit(f"the run in {run} is not a finished run of this workflow: a new utterance would run "
                             f"{sorted(planned) or plan.stderr[-2000:]}, not just {sorted(expected)}")
        runs = []
        for repeat in range(repeats):
            shutil.rmtree(folder / "results/speech" / label, ignore_errors=True)
            load = load_average()
            wall_s, peak_mb, _ = timed_process(command + ["--quiet", "all"], cwd=folder)
            rules = {}
            for tsv in (folder / "results/benchmarks").glob(f"*/*{label}.tsv"):
                row = tsv.read_text().splitlines()[1].split("\t")
                rules[tsv.parent.name] = {"s": float(row[0]), "max_rss_mb": float(row[2])}
            runs.append({"wall_s": wall_s, "real_time_factor": wall_s / duration_s, "peak_memory_mb": peak_mb,
                         "load_average_1min": load, "rules": rules})
        figures[label] = median_of(runs)
        print(f"workflow, new utterance, {label}: {figures[label]['wall_s']:.2f} s wall "
              f"(load {figures[label]['load_average_1min']}); per rule: "
              + ", ".join(f"{rule} {values['s']:.2f} s" for rule, values in sorted(figures[label]["rules"].items())),
              flush=True)
    return figures


def earlier_parts(figures, parts):
    """The parts not measured now (``--only``) from the last result of the same run and clip: each keeps the load
    average it was measured at."""
    from benchmarks.common import RESULTS

    try:
        earlier = json.loads((RESULTS / "utterance.json").read_text())
    except (OSError, ValueError):
        return {}
    if any(earlier.get(key) != figures[key] for key in ("clip", "run")):
        return {}
    return {part: earlier[part] for part in ("command", "warm", "workflow") if part not in parts and part in earlier}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", type=Path, default=REPOSITORY, help="a finished run's folder (holding results/)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--only", choices=("command", "warm", "workflow"), action="append")
    arguments = parser.parse_args()
    audio, transcript, duration_s = clip_and_transcript()
    parts = arguments.only or ["command", "warm", "workflow"]
    work = Path(tempfile.mkdtemp(prefix="talkmesh-utterance-"))
    try:
        model = copy_model(arguments.run.resolve(), work / "model")
        figures = {"clip": CLIP, "duration_s": duration_s, "run": str(arguments.run.resolve()),
                   "repeats": arguments.repeats}
        if "command" in parts:
            figures["command"] = command_figures(model, audio, transcript, duration_s, work, arguments.repeats)
        if "warm" in parts:
            figures["warm"] = warm_figures(model, audio, transcript, duration_s, work, arguments.repeats)
        if "workflow" in parts:
            figures["workflow"] = workflow_figures(arguments.run.resolve(), audio, transcript, duration_s, work,
                                                   arguments.repeats)
        write_result("utterance", {**earlier_parts(figures, parts), **figures})
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
