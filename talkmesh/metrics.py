"""Stage measures against the demo's ground truth, as flat ``{"name": number}`` dictionaries.

Only the metric rules call these; no stage reads the truth to do its job.
"""
import numpy as np

from talkmesh import flow, stabilize
from talkmesh.align import boundary_errors_ms
from talkmesh.io.textgrid import Alignment, Segment
from talkmesh.io.video import VideoReader


def truth_alignment(truth):
    """The words and phones of a studio recording as an Alignment (silences left as gaps)."""
    words = [Segment(float(s), float(e), str(w).lower()) for s, e, w in
             zip(truth["word_start_s"], truth["word_end_s"], truth["word_label"])]
    phones = [Segment(float(s), float(e), str(p)) for s, e, p in
              zip(truth["phone_start_s"], truth["phone_end_s"], truth["phone_label"]) if p != "SIL"]
    return Alignment(words=words, phones=phones, duration_s=float(truth["duration_s"]))


def align_metrics(alignment, truth):
    """Word and phone boundary errors of an alignment against the studio's own timing."""
    errors = boundary_errors_ms(alignment, truth_alignment(truth))
    figures = errors.metrics()
    estimated = np.array([p.label for p in alignment.phones])
    figures["phone_count"] = int(len(estimated))
    return figures


def stabilize_metrics(motion, truth):
    """Corner error of the recovered head motion against the true face-plane homographies (analysis size)."""
    size = tuple(int(v) for v in motion["analysis_size"])
    true = stabilize.scale_homographies(truth["homography"], tuple(int(v) for v in truth["image_size"]), size)
    errors = stabilize.corner_error_px(motion["homographies"], true, size)
    still = stabilize.corner_error_px(np.repeat(np.eye(3)[None], len(true), 0), true, size)
    return {"corner_error_mean_px": float(errors.mean()), "corner_error_p95_px": float(np.percentile(errors, 95)),
            "corner_error_max_px": float(errors.max()), "unstabilized_corner_error_mean_px": float(still.mean()),
            "analysis_width": size[0], "analysis_height": size[1], "frames": int(len(errors))}


def flow_metrics(mouth_path, flows):
    """Warp-back residual of the flows in the mouth crop, beside the residual of no flow at all (grey levels)."""
    reference, warped, unwarped = None, [], []
    for index, _, frame in VideoReader(mouth_path):
        if index == 0:
            reference = frame
        warped.append(flow.warp_back_residual(reference, frame, flows[index]))
        unwarped.append(flow.warp_back_residual(reference, frame, np.zeros_like(flows[index])))
    warped, unwarped = np.array(warped), np.array(unwarped)
    return {"warp_back_residual_mean_grey": float(warped.mean()),
            "warp_back_residual_p95_grey": float(np.percentile(warped, 95)),
            "no_flow_residual_mean_grey": float(unwarped.mean()), "frames": int(len(warped)),
            "mouth_width_px": int(flows.shape[2]), "mouth_height_px": int(flows.shape[1])}
