"""The whole workflow on a 10-minute demo corpus (the paper's length, about 18,000 frames at 29.97 fps).

    python -m benchmarks.run long_corpus                  # runs in $TALKMESH_LONG_DIR (default /tmp/talkmesh-long)
    python benchmarks/long_corpus.py --folder /tmp/x      # the same, elsewhere
    python benchmarks/long_corpus.py --collect-only       # re-read a finished (or interrupted) run's figures
    python benchmarks/long_corpus.py --seconds 90 --folder /tmp/main-job   # the main job as the README runs it
    python benchmarks/long_corpus.py --configfile presets/grid_s1.yaml --folder .   # the real-speaker preset, here:
                                                              # results/benchmarks/workflow_grid_s1.json

Runs ``snakemake all --cores 2`` on the defaults (640x480 demo, the default chunk counts) with
``demo.seconds: 600``, then reads Snakemake's per-job ``benchmark:`` files (results/benchmarks/**.tsv in the
run folder: wall seconds ``s`` and peak resident memory ``max_rss`` of the job's process tree, sampled by
Snakemake) and reports per rule: jobs, summed and longest job wall time, and the largest peak memory of any
of its jobs, beside each rule's declared ``mem_mb``. Writes results/benchmarks/long_corpus.json.

Figures are of one run on a shared 2-core machine: other work running at the same time slows every stage.
"""
import argparse
import csv
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from benchmarks.common import write_result  # noqa: E402

SECONDS = 600
LIMIT_MIB = 4096
DEFAULT_FOLDER = Path(os.environ.get("TALKMESH_LONG_DIR", "/tmp/talkmesh-long"))


def settings_file(folder, seconds, configfile=None):
    """The configfile the run uses: ``configfile`` as given, else ``long.yaml`` written in ``folder``, setting the
    demo's length."""
    if configfile is not None:
        return Path(configfile).resolve()
    folder.mkdir(parents=True, exist_ok=True)
    settings = folder / "long.yaml"
    settings.write_text(f"demo:\n  seconds: {seconds}\n")
    return settings


def run_workflow(folder, settings, cores):
    """Run the whole workflow in ``folder`` with the configfile ``settings``; return (wall seconds, snakemake's exit
    code)."""
    folder.mkdir(parents=True, exist_ok=True)
    command = ["snakemake", "all", "-s", str(ROOT / "Snakefile"), "--directory", str(folder), "--cores", str(cores),
               "--configfile", str(settings), "--rerun-incomplete", "--keep-going"]
    start = time.monotonic()
    with open(folder / "snakemake.log", "a") as log:
        code = subprocess.run(command, stdout=log, stderr=subprocess.STDOUT).returncode
    return time.monotonic() - start, code


def planned_jobs(folder, settings):
    """From a dry run of the folder with everything forced: ({benchmark file: rule}, {rule: declared mem_mb})."""
    result = subprocess.run(["snakemake", "all", "-n", "-F", "-s", str(ROOT / "Snakefile"), "--directory", str(folder),
                             "--cores", "2", "--configfile", str(settings)], capture_output=True, text=True)
    rules, declared, rule = {}, {}, None
    for line in result.stdout.splitlines():
        words = line.strip().split()
        if words[:1] in (["rule"], ["localrule"]) and len(words) == 2 and words[1].endswith(":"):
            rule = words[1][:-1]
        elif words[:1] == ["benchmark:"] and rule:
            rules[words[1]] = rule
        elif words[:1] == ["resources:"] and rule:
            for item in line.split("resources:")[1].split(","):
                key, _, value = item.strip().partition("=")
                if key == "mem_mb":
                    declared[rule] = max(declared.get(rule, 0), int(value))
    return rules, declared


def stage_figures(folder, rules):
    """Per rule: jobs, summed and longest wall time (s), and peak memory (MiB) over its jobs."""
    stages = {}
    for path in sorted((folder / "results" / "benchmarks").rglob("*.tsv")):
        relative = str(path.relative_to(folder))
        rule = rules.get(relative, Path(relative).parts[2].removesuffix(".tsv"))
        with open(path) as stream:
            rows = list(csv.DictReader(stream, delimiter="\t"))
        for row in rows[-1:]:  # the last attempt is the one that produced the output
            stage = stages.setdefault(rule, {"jobs": 0, "wall_s_sum": 0.0, "wall_s_max": 0.0, "peak_rss_mib": 0.0})
            stage["jobs"] += 1
            seconds, rss = float(row["s"]), float(row["max_rss"]) if row["max_rss"] not in ("", "NA", "-") else 0.0
            stage["wall_s_sum"] = round(stage["wall_s_sum"] + seconds, 1)
            stage["wall_s_max"] = round(max(stage["wall_s_max"], seconds), 1)
            stage["peak_rss_mib"] = round(max(stage["peak_rss_mib"], rss), 1)
    return stages


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--folder", type=Path, default=DEFAULT_FOLDER)
    parser.add_argument("--seconds", type=float, default=SECONDS)
    parser.add_argument("--cores", type=int, default=2)
    parser.add_argument("--collect-only", action="store_true", help="do not run, only read the folder's figures")
    parser.add_argument("--configfile", type=Path,
                        help="run this config instead of the demo (--seconds is then unused; its relative paths are "
                             "from --folder)")
    args = parser.parse_args(argv if argv is not None else [])
    settings = settings_file(args.folder, args.seconds, args.configfile)
    figures = {"folder": str(args.folder), "configfile": str(settings),
               "corpus_seconds": None if args.configfile else args.seconds, "cores": args.cores,
               "note": "one run on a shared 2-core machine; other jobs ran at the same time"}
    if not args.collect_only:
        wall_s, code = run_workflow(args.folder, settings, args.cores)
        figures.update(total_wall_s=round(wall_s, 1), snakemake_exit_code=code)
    with open(args.folder / "results" / "corpus" / "info.json") as stream:
        figures["corpus_frames"] = json.load(stream)["frame_count"]
    rules, declared = planned_jobs(args.folder, settings)
    stages = stage_figures(args.folder, rules)
    for rule, stage in stages.items():
        stage["declared_mem_mb"] = declared.get(rule)
    figures["stages"] = dict(sorted(stages.items(), key=lambda item: -item[1]["wall_s_sum"]))
    figures["slowest_stage"] = next(iter(figures["stages"]), None)
    figures["peak_rss_mib"] = max((stage["peak_rss_mib"] for stage in stages.values()), default=0.0)
    figures["largest_job_rule"] = max(stages, key=lambda rule: stages[rule]["peak_rss_mib"], default=None)
    figures["every_job_under_4_gib"] = figures["peak_rss_mib"] < LIMIT_MIB
    over = [rule for rule, stage in stages.items()
            if stage["declared_mem_mb"] is not None and stage["peak_rss_mib"] > stage["declared_mem_mb"]]
    figures["rules_above_their_declared_memory"] = over
    # another config's figures are kept apart: results/benchmarks/workflow_<config name>.json
    return write_result(f"workflow_{args.configfile.stem}" if args.configfile else "long_corpus", figures)


if __name__ == "__main__":
    main(sys.argv[1:])
