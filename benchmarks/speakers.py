"""Every figure on every speaker: the demo workflow on studio seeds 1-5 at 45 s and 90 s (issue 19's seed matrix).

    python -m benchmarks.run speakers                        # every cell, one at a time, in $TALKMESH_SPEAKERS_DIR
    nohup python benchmarks/speakers.py --jobs 2 &           # in the background, two cells at once (1 core each)
    python benchmarks/speakers.py --cells 1:45,2:90          # a subset, as seed:seconds
    python benchmarks/speakers.py --collect-only             # only gather the figures of the cells already run

Each cell ``seed<S>_<L>`` is its own run folder (default /tmp/talkmesh-speakers/seed<S>_<L>) with a configfile
``cell.yaml`` setting ``demo.seed`` and ``demo.seconds``, run as ``nice -n 10 snakemake all --cores N
--directory <cell> --configfile <cell>/cell.yaml``. Seed 0, on which the defaults were chosen, is never a cell.
A cell whose run finished (``finished.json`` beside it, written only after Snakemake exits 0) is not run again;
an interrupted one resumes where Snakemake left it. ``--jobs`` cells run at once, each with
``--cores // --jobs`` cores.

Gathered: every number of each cell's results/metrics/*.json as ``<file>.<figure>`` (``speech_video.
trajectory_closures_closed_fraction``), per cell, with the mean over cells and the worst cell per figure.
Worst is the bad direction of the figure, decided by its name through `DIRECTIONS` (first pattern that
matches): higher is better for PSNR, SSIM, correlations, closure fractions and the share of word boundaries
within 40 ms; closest to zero is better for lags and drift; lower is better for every error, residual, NRMSE
and error ratio; counts and sizes (frames, closures, widths, fitted smoothness, the closed-lip gaps and
thresholds learnt from the corpus) have no direction and no worst cell. Writes results/benchmarks/speakers.json and prints a markdown table.

Hours of work on the shared 2-core machine: not part of CI.
"""
import argparse
import json
import math
import os
import re
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from benchmarks.common import write_result

SEEDS = (1, 2, 3, 4, 5)
SECONDS = (45, 90)
DEFAULT_FOLDER = Path(os.environ.get("TALKMESH_SPEAKERS_DIR", "/tmp/talkmesh-speakers"))
FINISHED = "finished.json"

HIGHER, LOWER, NEAR_ZERO = "higher", "lower", "near_zero"
DIRECTIONS = (
    (r"lag_frames(_max_abs)?$|drift", NEAR_ZERO),
    (r"(^|_)(frames|closures|count|boundaries|width|height|width_px|height_px|smoothness_median|ridge|chosen)$", None),
    (r"(gap|threshold)_px$", None),
    (r"psnr|ssim|correlation|closures_closed_fraction|within_\d+ms", HIGHER),
    (r"error|residual|nrmse|over_better_baseline", LOWER),
)
"""(pattern on the figure's name after its file, better direction): the first pattern found in the name wins;
``None`` is a count or size, without a worst cell. A figure no pattern matches has no direction either and is
listed under ``figures_without_direction``, so that a new figure is noticed and given one here."""


def cell_name(seed, seconds):
    return f"seed{seed}_{seconds:g}"


def parse_cells(text):
    """``"1:45,2:90"`` -> [(1, 45), (2, 90)]; seed 0 is refused (the defaults were chosen on it)."""
    cells = []
    for item in text.split(","):
        seed, _, seconds = item.strip().partition(":")
        if not seed.isdigit() or not re.fullmatch(r"\d+(\.\d+)?", seconds):
            raise SystemExit(f"--cells: '{item}' is not seed:seconds (for example 1:45,2:90)")
        if int(seed) == 0:
            raise SystemExit("--cells: seed 0 is the speaker the defaults were chosen on; use seeds 1 and up")
        cells.append((int(seed), float(seconds) if "." in seconds else int(seconds)))
    return cells


def direction_rule(figure):
    """The first `DIRECTIONS` entry ``(pattern, direction)`` found in the name of ``<file>.<name>``, or None."""
    name = figure.split(".", 1)[-1]
    return next((rule for rule in DIRECTIONS if re.search(rule[0], name)), None)


def read_cell(folder):
    """Every number of ``folder``/results/metrics/*.json, as {"<file>.<figure>": float}; {} when none yet."""
    figures = {}
    for path in sorted((Path(folder) / "results" / "metrics").glob("*.json")):
        try:
            data = json.loads(path.read_text())
        except json.JSONDecodeError:
            continue  # a metric being written at this moment: gathered next time
        for key, value in _flatten(data):
            if isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value):
                figures[f"{path.stem}.{key}"] = float(value)
    return figures


def _flatten(data, prefix=""):
    if isinstance(data, dict):
        for key, value in data.items():
            yield from _flatten(value, f"{prefix}{key}" if not prefix else f"{prefix}.{key}")
    elif not isinstance(data, list):
        yield prefix, data


def worst_cell(values, direction):
    """(cell, value) of ``values`` ({cell: float}) that is worst in ``direction``; None without a direction."""
    if direction is None or not values:
        return None
    badness = {HIGHER: lambda v: -v, LOWER: lambda v: v, NEAR_ZERO: abs}[direction]
    cell = max(values, key=lambda name: badness(values[name]))
    return cell, values[cell]


def gather(cells):
    """Per figure over the cells: mean, worst cell and its value, and the number of cells it was measured in.

    Parameters
    ----------
    cells : dict of str to dict of str to float
        Per cell name, its `read_cell` figures.

    Returns
    -------
    figures : dict of str to dict
        ``{"direction", "mean", "worst_cell", "worst", "cells"}`` per figure, sorted by name.
    unknown : list of str
        Figures no `DIRECTIONS` pattern matches.
    """
    names = sorted({figure for values in cells.values() for figure in values})
    figures, unknown = {}, []
    for figure in names:
        values = {cell: measured[figure] for cell, measured in cells.items() if figure in measured}
        rule = direction_rule(figure)
        direction = rule[1] if rule else None
        worst = worst_cell(values, direction)
        figures[figure] = {"direction": direction, "mean": float(sum(values.values()) / len(values)),
                           "worst_cell": worst[0] if worst else None, "worst": worst[1] if worst else None,
                           "cells": len(values)}
        if rule is None:
            unknown.append(figure)
    return figures, unknown


def table(cells, figures):
    """A markdown table: one row per figure, one column per cell, then the mean and the worst cell."""
    names = list(cells)
    rows = [["figure", "better", *names, "mean", "worst"], ["---"] * (len(names) + 4)]
    for figure, summary in figures.items():
        worst = f"{_number(summary['worst'])} ({summary['worst_cell']})" if summary["worst_cell"] else ""
        rows.append([figure, summary["direction"] or "", *(_number(cells[name].get(figure)) for name in names),
                     _number(summary["mean"]), worst])
    return "\n".join("| " + " | ".join(row) + " |" for row in rows)


def _number(value):
    if value is None:
        return "–"
    return f"{value:.0f}" if float(value).is_integer() and abs(value) >= 10 else f"{value:.3g}"


def cell_command(folder, cores):
    return ["nice", "-n", "10", "snakemake", "all", "-s", str(ROOT / "Snakefile"), "--directory", str(folder),
            "--cores", str(cores), "--configfile", str(folder / "cell.yaml"), "--rerun-incomplete"]


def start_cell(folder, seed, seconds, cores):
    """Start one cell's run in the background, its output to ``snakemake.log``; return (process, start time)."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "cell.yaml").write_text(f"demo:\n  seed: {seed}\n  seconds: {seconds}\n")
    with open(folder / "snakemake.log", "a") as log:  # the child keeps its own copy of the descriptor
        process = subprocess.Popen(cell_command(folder, cores), stdout=log, stderr=subprocess.STDOUT)
    return process, time.monotonic()


def run_cells(root, cells, jobs, cores):
    """Run the unfinished cells, ``jobs`` at a time; return {cell: exit code} of the ones run."""
    waiting = [(seed, seconds) for seed, seconds in cells if not (root / cell_name(seed, seconds) / FINISHED).exists()]
    running, codes = {}, {}
    per_cell = max(1, cores // jobs)
    while waiting or running:
        while waiting and len(running) < jobs:
            seed, seconds = waiting.pop(0)
            name = cell_name(seed, seconds)
            print(f"speakers: {name} started ({per_cell} cores), {len(waiting)} waiting", flush=True)
            running[name] = start_cell(root / name, seed, seconds, per_cell)
        time.sleep(5)
        for name, (process, started) in list(running.items()):
            if process.poll() is None:
                continue
            wall_s = time.monotonic() - started
            codes[name] = process.returncode
            if process.returncode == 0:
                (root / name / FINISHED).write_text(json.dumps({"wall_s": round(wall_s, 1), "cores": per_cell}) + "\n")
            print(f"speakers: {name} exited {process.returncode} after {wall_s:.0f} s", flush=True)
            del running[name]
    return codes


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--folder", type=Path, default=DEFAULT_FOLDER, help="where the cell folders are")
    parser.add_argument("--cells", type=parse_cells, default=[(s, L) for s in SEEDS for L in SECONDS],
                        help="seed:seconds,... (default: seeds 1-5 at 45 and 90 s)")
    parser.add_argument("--jobs", type=int, default=1, help="cells run at once (default 1)")
    parser.add_argument("--cores", type=int, default=2, help="cores shared by the cells running at once")
    parser.add_argument("--collect-only", action="store_true", help="do not run, only gather the cells' figures")
    args = parser.parse_args(argv if argv is not None else [])
    codes = {} if args.collect_only else run_cells(args.folder, args.cells, max(1, args.jobs), args.cores)
    cells, status = {}, {}
    for seed, seconds in args.cells:
        folder = args.folder / cell_name(seed, seconds)
        finished = folder / FINISHED
        status[cell_name(seed, seconds)] = (json.loads(finished.read_text()) if finished.exists()
                                           else {"finished": False, "exit_code": codes.get(cell_name(seed, seconds))})
        cells[cell_name(seed, seconds)] = read_cell(folder)
    figures, unknown = gather({name: values for name, values in cells.items() if values})
    result = write_result("speakers", {
        "folder": str(args.folder), "cells": status, "directions": "higher, lower or near_zero is better; "
        "none: a count or size", "figures_without_direction": unknown, "summary": figures, "per_cell": cells})
    print(table({name: values for name, values in cells.items() if values}, figures))
    return result


if __name__ == "__main__":
    main(sys.argv[1:])
