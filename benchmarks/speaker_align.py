"""The speaker aligner of a finished run against GRID speaker s1's own word timing, on takes of his that the GRID
preset neither trains on nor tests: the 100 clips at positions 3 and 4 modulo 5 of the 250 sorted by name (the
preset trains on positions 0 and 1, and tests 5 clips at positions 2 modulo 5).

Each take is aligned by pocketsphinx with the words of its ``.align`` file, then realigned with the run's HMMs of
his phones (``results/corpus/speaker_aligner.npz``, `talkmesh.corpus.speaker_align`). Figures for both: word
boundaries within 40 ms of the ``.align`` timing, the mean error, and the same for a sentence's first word's start,
its last word's end and the boundaries between; per take, how many gain or lose 2 boundaries or more.

Usage::

    python benchmarks/speaker_align.py [--run results] [--data ../shared/data] [--positions 3,4] [--limit N]
"""
import argparse
import logging
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.common import write_result  # noqa: E402

TOLERANCE_MS = 40.0
KINDS = ("first_start", "last_end", "inner")


def boundary_kinds(estimated, truth):
    """Word boundary errors of an alignment against a known one, by kind.

    Parameters
    ----------
    estimated, truth : talkmesh.io.textgrid.Alignment
        Of the same words (an Alignment lists no silence); a take whose words differ gives nothing.

    Returns
    -------
    dict of str to (n,) float64
        Absolute errors (ms, `talkmesh.corpus.align.boundary_errors_ms`) under ``first_start`` (the first word's
        start), ``last_end`` (the last word's end) and ``inner`` (every other start and end); empty arrays when
        the words differ.
    """
    from talkmesh.corpus.align import boundary_errors_ms

    if [word.label for word in estimated.words] != [word.label for word in truth.words] or not truth.words:
        return {kind: np.zeros(0) for kind in KINDS}
    errors = boundary_errors_ms(estimated, truth).words_ms  # start and end of each word, in order
    return {"first_start": errors[:1], "last_end": errors[-1:], "inner": errors[1:-1]}


def summarize(per_take):
    """Figures of one aligner over the takes: ``per_take`` a list of :func:`boundary_kinds` results."""
    figures = {}
    every = np.concatenate([np.concatenate([take[kind] for kind in KINDS]) for take in per_take])
    figures["word_boundaries_within_40ms"] = float(np.mean(every <= TOLERANCE_MS))
    figures["word_boundary_error_mean_ms"] = float(every.mean())
    for kind in KINDS:
        errors = np.concatenate([take[kind] for take in per_take])
        figures[f"{kind}_within_40ms"] = float(np.mean(errors <= TOLERANCE_MS))
    figures["word_boundaries"] = int(len(every))
    return figures


def validation_names(data, positions):
    names = sorted(path.stem for path in (data / "video" / "grid_s1" / "video").glob("*.mpg"))
    return [name for index, name in enumerate(names) if index % 5 in positions]


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--run", type=Path, default=Path("results"), help="a finished run's results/ folder")
    parser.add_argument("--data", type=Path, default=Path(os.environ.get("TALKMESH_DATA", ROOT.parent / "shared/data")))
    parser.add_argument("--positions", default="3,4", help="which takes: positions modulo 5 of the 250 by name")
    parser.add_argument("--limit", type=int, default=None, help="only the first N of them")
    arguments = parser.parse_args()

    from talkmesh.corpus.align import align
    from talkmesh.corpus.speaker_align import realign_recording
    from talkmesh.corpus.takes import transcript_arguments
    from talkmesh.io.textgrid import read_align

    logging.getLogger("talkmesh").setLevel(logging.ERROR)  # each realignment's progress
    model = arguments.run / "corpus" / "speaker_aligner.npz"
    if not model.is_file():
        raise SystemExit(f"{model}: no speaker aligner; run the GRID preset (presets/grid_s1.yaml) first")
    grid = arguments.data / "video" / "grid_s1"
    names = validation_names(arguments.data, {int(value) for value in arguments.positions.split(",")})
    names = names[:arguments.limit]
    before, after, started = [], [], time.perf_counter()
    for name in names:
        video, timing = grid / "video" / f"{name}.mpg", grid / "align" / f"{name}.align"
        truth = read_align(timing)
        aligned = align(video, **transcript_arguments(timing))
        before.append(boundary_kinds(aligned, truth))
        after.append(boundary_kinds(realign_recording(model, video, aligned), truth))
    within = [[int(np.sum(np.concatenate(list(take.values())) <= TOLERANCE_MS)) for take in side]
              for side in (before, after)]
    gains = np.subtract(within[1], within[0])
    write_result("speaker_align", {
        "model": str(model), "takes": len(names), "positions_modulo_5": arguments.positions,
        "pocketsphinx": summarize(before), "speaker_aligner": summarize(after),
        "takes_gaining_2_or_more": int(np.sum(gains >= 2)), "takes_losing_2_or_more": int(np.sum(gains <= -2)),
        "wall_s": round(time.perf_counter() - started, 1)})


if __name__ == "__main__":
    main()
