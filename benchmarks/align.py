"""Speed and accuracy of forced alignment.

Real-time factor (alignment wall time, model loading included, over audio duration; target <= 0.1;
also in process CPU time, which other jobs on a shared machine disturb less) on
about 85 s of espeak-ng speech (30 Harvard sentences, 0.4 s pauses) and on the real clips in
``TALKMESH_DATA`` (``../shared/data`` by default). Accuracy: word and phone boundary errors against
espeak's timing; on the LibriVox clips, agreement with the CMU decoder's own word boundaries shipped
beside them (pocketsphinx output, not hand labels).

Usage::

    python benchmarks/align.py [--data DIR] [--repeats 3] [--out results/benchmarks/align.json]
"""
import argparse
import csv
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from talkmesh.corpus.align import align, boundary_errors_ms, normalize_transcript  # noqa: E402
from talkmesh.io.atomic import atomic_path  # noqa: E402
from talkmesh.io.textgrid import Alignment, Segment  # noqa: E402
from tests.test_align import SENTENCES, speak, write_audio  # noqa: E402


def machine_info():
    """CPU, core count, load and library versions: what the timings depend on."""
    from importlib.metadata import version

    cpu = next((line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text().splitlines()
                if line.startswith("model name")), platform.processor()) if Path("/proc/cpuinfo").exists() \
        else platform.processor()
    return {"cpu": cpu, "cores": os.cpu_count(), "load_average_1min": os.getloadavg()[0],
            "platform": platform.platform(), "python": platform.python_version(),
            "pocketsphinx": version("pocketsphinx"), "numpy": version("numpy")}


def timed_align(path, transcript, repeats):
    """Alignment and the fastest of ``repeats`` runs as (wall s, CPU s); each run loads the model afresh."""
    times = []
    for _ in range(repeats):
        wall_start, cpu_start = time.perf_counter(), time.process_time()
        alignment = align(path, transcript)
        times.append((time.perf_counter() - wall_start, time.process_time() - cpu_start))
    return alignment, min(times)


def benchmark_synthetic(folder, repeats):
    audio, truth = speak(SENTENCES)
    path = write_audio(folder / "corpus.wav", audio)
    alignment, (seconds, cpu_seconds) = timed_align(path, " ".join(SENTENCES), repeats)
    result = {"duration_s": truth.duration_s, "align_s": seconds, "real_time_factor": seconds / truth.duration_s,
              "real_time_factor_cpu": cpu_seconds / truth.duration_s}
    result.update(boundary_errors_ms(alignment, truth).metrics())
    return result


def cmu_reference(json_path, duration_s):
    """Word timing the CMU decoder wrote beside a LibriVox clip, as an Alignment (words only)."""
    decoded = json.loads(json_path.read_text())
    words = [Segment(word["b"], word["b"] + word["d"], word["t"].split("(")[0]) for word in decoded["w"]
             if not word["t"].startswith(("<", "["))]
    return Alignment(words=words, phones=[], duration_s=duration_s)


def benchmark_real(data, repeats):
    clips = []
    for folder in ("speech", "video/grid"):
        with open(data / folder / "TRANSCRIPTS.tsv", encoding="utf-8") as table:
            rows = list(csv.reader(table, delimiter="\t"))
        column = next(i for i, name in enumerate(rows[0]) if name.startswith("transcript"))
        clips += [(data / folder / row[0], row[column]) for row in rows[1:]]
    per_clip, total_audio_s, total_align_s, total_cpu_s, cmu_errors_ms = [], 0.0, 0.0, 0.0, []
    for path, transcript in clips:
        alignment, (seconds, cpu_seconds) = timed_align(path, transcript, repeats)
        total_audio_s += alignment.duration_s
        total_align_s += seconds
        total_cpu_s += cpu_seconds
        entry = {"file": str(path.relative_to(data)), "duration_s": alignment.duration_s, "align_s": seconds,
                 "real_time_factor": seconds / alignment.duration_s,
                 "words_match_transcript": [w.label for w in alignment.words] == normalize_transcript(transcript)}
        reference = path.with_suffix(".json")
        if reference.exists():
            errors = boundary_errors_ms(alignment, cmu_reference(reference, alignment.duration_s)).words_ms
            entry["cmu_word_boundaries_within_40ms"] = float(np.mean(errors <= 40))
            cmu_errors_ms.append(errors)
        per_clip.append(entry)
    summary = {"clips": len(clips), "duration_s": total_audio_s, "align_s": total_align_s,
               "real_time_factor": total_align_s / total_audio_s, "real_time_factor_cpu": total_cpu_s / total_audio_s}
    if cmu_errors_ms:
        errors = np.concatenate(cmu_errors_ms)
        summary["cmu_word_boundaries_within_40ms"] = float(np.mean(errors <= 40))
        summary["cmu_word_boundary_error_median_ms"] = float(np.median(errors))
    return summary, per_clip


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", type=Path,
                        default=Path(os.environ.get("TALKMESH_DATA", ROOT.parent / "shared" / "data")))
    parser.add_argument("--repeats", type=int, default=3, help="runs per input; the fastest counts")
    parser.add_argument("--out", type=Path, default=ROOT / "results" / "benchmarks" / "align.json")
    arguments = parser.parse_args()
    results = {"machine": machine_info(), "target_real_time_factor": 0.1}
    with tempfile.TemporaryDirectory() as folder:
        results["synthetic"] = benchmark_synthetic(Path(folder), arguments.repeats)
    print(f"synthetic {results['synthetic']['duration_s']:.1f} s: RTF {results['synthetic']['real_time_factor']:.3f} "
          f"(CPU {results['synthetic']['real_time_factor_cpu']:.3f}), "
          f"word boundaries within 40 ms {results['synthetic']['word_boundaries_within_40ms']:.3f}, "
          f"median word {results['synthetic']['word_boundary_error_median_ms']:.1f} ms, "
          f"median phone {results['synthetic']['phone_boundary_error_median_ms']:.1f} ms")
    if arguments.data.is_dir():
        results["real"], results["real_clips"] = benchmark_real(arguments.data, arguments.repeats)
        print(f"real {results['real']['clips']} clips, {results['real']['duration_s']:.1f} s: "
              f"RTF {results['real']['real_time_factor']:.3f} (CPU {results['real']['real_time_factor_cpu']:.3f}); LibriVox agreement with the CMU decoder: "
              f"{results['real'].get('cmu_word_boundaries_within_40ms', float('nan')):.3f} within 40 ms")
    else:
        print(f"real clips skipped: no data at {arguments.data}")
    results["machine"]["load_average_1min_after"] = os.getloadavg()[0]
    with atomic_path(arguments.out) as temporary:
        temporary.write_text(json.dumps(results, indent=2) + "\n")
    print(f"wrote {arguments.out}")


if __name__ == "__main__":
    main()
