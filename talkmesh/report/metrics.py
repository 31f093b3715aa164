"""Stage measures against the demo's ground truth, as flat ``{"name": number}`` dictionaries.

Only the metric rules call these; no stage reads the truth to do its job.
"""
import numpy as np

from talkmesh.corpus import flow, homography
from talkmesh.corpus.align import boundary_errors_ms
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
    true = homography.scale_homographies(truth["homography"], tuple(int(v) for v in truth["image_size"]), size)
    errors = homography.corner_error_px(motion["homographies"], true, size)
    still = homography.corner_error_px(np.repeat(np.eye(3)[None], len(true), 0), true, size)
    rows, columns = np.nonzero(motion["mask"])
    box = (columns.min(), rows.min(), columns.max(), rows.max())
    at_mask = homography.corner_error_px(motion["homographies"], true, size, box=box)
    return {"corner_error_mean_px": float(errors.mean()), "corner_error_p95_px": float(np.percentile(errors, 95)),
            "mask_box_corner_error_mean_px": float(at_mask.mean()),
            "mask_box_corner_error_p95_px": float(np.percentile(at_mask, 95)),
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


def track_metrics(points, true_points):
    """Tracking error against the true image points: mean, 95th percentile, as px and % of the inter-ocular
    distance, per-region means, and the drift trend (slope of the per-frame mean error, px per 100 frames)."""
    from talkmesh.core.features import EYE_OUTER_CORNERS, INNER_LIP

    error = np.linalg.norm(np.asarray(points) - np.asarray(true_points), axis=-1)  # (T, 48)
    interocular = np.linalg.norm(true_points[0, EYE_OUTER_CORNERS[0]] - true_points[0, EYE_OUTER_CORNERS[1]])
    per_frame = error.mean(axis=1)
    slope = np.polyfit(np.arange(len(per_frame)), per_frame, 1)[0] if len(per_frame) > 1 else 0.0
    others = np.setdiff1d(np.arange(48), INNER_LIP)
    return {"point_error_mean_px": float(error.mean()), "point_error_p95_px": float(np.percentile(error, 95)),
            "point_error_mean_percent_iod": float(100 * error.mean() / interocular),
            "inner_lip_error_mean_px": float(error[:, INNER_LIP].mean()),
            "other_points_error_mean_px": float(error[:, others].mean()),
            "drift_px_per_100_frames": float(100 * slope), "frames": int(len(error))}


def face_width(neutral, face_ids):
    """The width (x extent) of the face region of the neutral mesh."""
    return float(np.ptp(neutral[face_ids, 0]))


def lip_vertex_error(meshes, true_meshes, lip_ids, width):
    """Mean over frames of the largest lip-vertex distance, as % of the face width. meshes (T, n, 3)."""
    distance = np.linalg.norm(np.asarray(meshes)[:, lip_ids] - np.asarray(true_meshes)[:, lip_ids], axis=-1)
    return float(100 * distance.max(axis=1).mean() / width)


def mean_viseme_meshes(corpus_meshes, corpus_phones, phones):
    """The mean-viseme baseline: for each frame, the mean of the corpus meshes whose phone has its viseme.

    Visemes are the 15 of :data:`talkmesh.export.timeline.VISEMES` (ARPAbet through ``ARPABET_TO_VISEME``); a viseme
    the corpus never shows takes the mean of the silent frames.

    Parameters
    ----------
    corpus_meshes : (C, n, 3) float
        True meshes of the corpus frames.
    corpus_phones, phones : (C,) and (T,) str
        ARPAbet phone (or ``SIL``) of each corpus frame and of each frame to predict.

    Returns
    -------
    (T, n, 3) float64
    """
    from talkmesh.export.timeline import ARPABET_TO_VISEME

    def viseme(phone):
        return ARPABET_TO_VISEME.get(str(phone).upper().rstrip("012"), "sil")

    corpus_visemes = np.array([viseme(phone) for phone in corpus_phones])
    means = {label: np.asarray(corpus_meshes)[corpus_visemes == label].mean(axis=0, dtype=np.float64)
             for label in np.unique(corpus_visemes)}
    fallback = means.get("sil", np.asarray(corpus_meshes).mean(axis=0, dtype=np.float64))
    return np.stack([means.get(viseme(phone), fallback) for phone in phones])


def mesh_metrics(meshes, true_meshes, neutral, regions, viseme_meshes=None):
    """End-to-end mesh error of an animation against the truth, beside the neutral-face baseline and, when
    ``viseme_meshes`` (T, n, 3) is given, the mean-viseme baseline (:func:`mean_viseme_meshes`)."""
    width = face_width(neutral, regions["face"])
    lips, face = regions["lips"], regions["face"]
    still = np.repeat(neutral[None], len(true_meshes), axis=0)
    mean_error = np.linalg.norm(np.asarray(meshes)[:, face] - true_meshes[:, face], axis=-1).mean()
    figures = {"lip_vertex_error_percent": lip_vertex_error(meshes, true_meshes, lips, width),
               "neutral_baseline_lip_vertex_error_percent": lip_vertex_error(still, true_meshes, lips, width),
               "face_vertex_error_mean_percent": float(100 * mean_error / width),
               "face_width_cm": width, "frames": int(len(meshes))}
    if viseme_meshes is not None:
        figures["mean_viseme_baseline_lip_vertex_error_percent"] = lip_vertex_error(viseme_meshes, true_meshes,
                                                                                    lips, width)
        figures["lip_vertex_error_over_better_baseline"] = _over_better_baseline(figures)
    return figures


def _over_better_baseline(figures):
    """The lip vertex error over the better (lower) of the neutral-face and mean-viseme baselines'."""
    better = min(figures["neutral_baseline_lip_vertex_error_percent"],
                 figures["mean_viseme_baseline_lip_vertex_error_percent"])
    return figures["lip_vertex_error_percent"] / better


def animation_metrics(meshes, truth, corpus_truth, neutral, regions, points=None):
    """One clip's measures: its meshes against the true meshes (:func:`mesh_metrics`, with the mean-viseme
    baseline from the corpus truth) and, when given, its tracked points against the true points.

    Parameters
    ----------
    meshes : (T, n, 3) float
        The clip's meshes. Speech meshes follow the alignment's length, so only the first
        ``min(T, len(truth["vertices"]))`` frames are compared.
    truth, corpus_truth : mapping
        The clip's and the corpus's truth (``results/demo/truth/*.npz``): ``vertices (T, n, 3)``,
        ``frame_phone (T,)`` str, and for the clip ``points (T, 48, 2)``.
    neutral : (n, 3) float
    regions : dict of str to (k,) int
        At least ``lips`` and ``face``.
    points : (T, 48, 2) float, optional
        Tracked points in the true render's image (a drive video of it); None for a synthesized face.

    Returns
    -------
    dict
        :func:`track_metrics` figures (with ``points``), then :func:`mesh_metrics` figures.
    """
    frames = min(len(meshes), len(truth["vertices"]))
    true_meshes = truth["vertices"][:frames].astype(np.float64)
    phones = truth["frame_phone"][:frames]
    figures = {} if points is None else track_metrics(points, truth["points"])
    viseme_meshes = mean_viseme_meshes(corpus_truth["vertices"], corpus_truth["frame_phone"], phones)
    figures.update(mesh_metrics(meshes[:frames], true_meshes, neutral, regions, viseme_meshes))
    return figures


def mesh_figure_names(figures):
    """The names of the mesh measures among a clip's figures (:func:`mesh_metrics`)."""
    return [name for name in figures if "vertex_error" in name]


def track_figure_names(figures):
    """The names of the tracking measures among a clip's figures (:func:`track_metrics`)."""
    return [name for name in figures if "point" in name or "lip_error" in name or "drift" in name]


def summarize_clips(clips, names):
    """Frame-weighted means of the figures ``names`` over clips, and their frames in all.

    ``lip_vertex_error_over_better_baseline`` is the ratio of the means, not a mean of the clips' ratios.

    Parameters
    ----------
    clips : sequence of dict
        Each clip's figures, with ``frames``.
    names : sequence of str

    Returns
    -------
    dict
    """
    frames = np.array([figures["frames"] for figures in clips], dtype=float)
    summary = {**{name: float(np.average([figures[name] for figures in clips], weights=frames)) for name in names},
               "frames": int(frames.sum())}
    if "lip_vertex_error_over_better_baseline" in summary:
        summary["lip_vertex_error_over_better_baseline"] = _over_better_baseline(summary)
    return summary
