"""Tracking speed and accuracy on the demo's held-out renders (640x480) against their truth.

Run from the repository root: ``python benchmarks/track.py``. Needs ``results/demo`` (``snakemake --cores 2
demo``). Prints the figures and writes ``results/benchmarks/track.json``:

- ``frames_per_s``: :func:`talkmesh.tracking.tracker.track_points` including decoding, one stream;
- ``error_mean_px``, ``error_p95_px``, and the same in % of the inter-ocular distance (outer eye corners, frame 0);
- ``drift_px_per_100_frames``: slope of the per-frame mean error over time;
- per region (inner lips and the rest), the eye tops in blinks (frames where an eye's true opening is under
  60 % of its median), and the same figures for variants: chained only (the keyframe alignment never
  accepted), without the one-sided windows of the boundary points, without the outer lip points' place
  along the lip (``outer_lip_spacing=0``) or across it (``outer_lip_across=0``), and without the eyelids' own
  prediction (``lid_windows=False``).
"""
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from benchmarks.common import write_result  # noqa: E402
from talkmesh.core.features import EYE_OUTER_CORNERS, FEATURE_INDEX, INNER_LIP  # noqa: E402
from talkmesh.tracking import tracker  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "results" / "demo"


def measure(videos, **settings):
    errors, drifts, frames, seconds, interocular, blinks = [], [], 0, 0.0, [], []
    for video, truth_path in videos:
        with np.load(truth_path) as truth:
            points = truth["points"]
        start = time.perf_counter()
        result = tracker.track_points(video, points[0], **settings)
        seconds += time.perf_counter() - start
        error = np.linalg.norm(result.points - points, axis=2)
        frames += len(error)
        errors.append(error)
        per_frame = error.mean(axis=1)
        drifts.append(np.polyfit(np.arange(len(per_frame)), per_frame, 1)[0] * 100)
        interocular.append(np.linalg.norm(points[0, EYE_OUTER_CORNERS[0]] - points[0, EYE_OUTER_CORNERS[1]]))
        for side in ("right", "left"):
            top, bottom = FEATURE_INDEX[f"{side}_eye_top"], FEATURE_INDEX[f"{side}_eye_bottom"]
            opening = np.linalg.norm(points[:, top] - points[:, bottom], axis=1)
            blinks.append(error[opening < 0.6 * np.median(opening), top])
    error = np.concatenate(errors)
    scale = 100 / np.mean(interocular)
    others = np.setdiff1d(np.arange(48), INNER_LIP)
    return {"frames": frames, "frames_per_s": round(frames / seconds, 1),
            "error_mean_px": round(float(error.mean()), 3), "error_p95_px": round(float(np.percentile(error, 95)), 3),
            "error_mean_pct_interocular": round(float(error.mean() * scale), 3),
            "error_p95_pct_interocular": round(float(np.percentile(error, 95) * scale), 3),
            "error_mean_px_without_inner_lip": round(float(error[:, others].mean()), 3),
            "error_mean_px_inner_lip": round(float(error[:, list(INNER_LIP)].mean()), 3),
            "error_mean_px_eye_tops_in_blinks": round(float(np.concatenate(blinks).mean()), 3),
            "drift_px_per_100_frames": round(float(np.mean(drifts)), 3)}


def main():
    videos = [(path, DEMO / "truth" / "heldout" / f"{path.parent.name}.npz")
              for path in sorted((DEMO / "heldout").glob("*/video.mp4"))]
    videos = [(v, t) for v, t in videos if t.is_file()]
    if not videos:
        print(f"no held-out renders under {DEMO / 'heldout'}; run `snakemake --cores 2 demo` first")
        return None
    figures = {"videos": [str(v.relative_to(ROOT)) for v, _ in videos], **measure(videos)}
    figures["chained_only"] = measure(videos, min_template_correlation=2.0)
    figures["without_boundary_windows"] = measure(videos, boundary_windows=False)
    figures["without_outer_lip_spacing"] = measure(videos, outer_lip_spacing=0)
    figures["without_outer_lip_across"] = measure(videos, outer_lip_across=0)
    figures["without_lid_windows"] = measure(videos, lid_windows=False)
    return write_result("track", figures)


if __name__ == "__main__":
    main()
