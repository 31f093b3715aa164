"""Synthesized mouth videos measured against the demo's true renders (``DESIGN.md`` "Measures", mmm row).

Only metric rules and benchmarks call these; no stage reads the truth to do its job.

A held-out sentence's true render moves its head differently from the corpus head the mouth is pasted on, so
the comparison is made in the corpus's stabilized frame: the render's first frame is registered once onto the
corpus's first stabilized frame (ECC homography on the face outside the mouth box, started from the feature
points), and every frame is brought in by its true homography composed with that; the true feature points go
the same way. The synthesized side is the mouth crop the workflow wrote and the MMM shape parameters it was
rendered from: the lip points of the corpus reference frame, carried by the synthetic flow ``C^s``, are where
the synthesized lips are.

Measures per sentence, for any number of synthesized versions (the trained trajectory model, the viseme-lookup
baseline):

- ``mouth_psnr_db``, ``mouth_ssim``: in the mouth mask, mean over frames;
- ``lip_landmark_error_percent``: mean distance of the 20 lip points (outer and inner contour), as % of the
  reference mouth width (corner to corner);
- ``closures_closed_fraction``: of the true /p b m/ segments in which the true lips close, the fraction in
  which the synthesized lips close too (inner-lip gap at most the corpus's own closed-lip threshold in some
  frame of the segment; `corpus_closure_thresholds`: the thresholds and the gaps they come from are written
  beside the figures);
- ``lag_frames``: the shift of the synthesized mouth opening (inner-lip gap) that best correlates with the true
  one, positive when the synthesized mouth is late.
"""
import cv2
import numpy as np

from talkmesh.core.errors import InputError
from talkmesh.core.features import (
    INNER_LIP, INNER_LIP_LOWER_MIDDLE, INNER_LIP_UPPER_MIDDLE, MOUTH_CORNERS, OUTER_LIP, inner_gap_px)
from talkmesh.corpus import face_regions, stabilize
from talkmesh.corpus import homography as homography_fit
from talkmesh.io.video import VideoReader
from talkmesh.mmm import morphable
from talkmesh.mmm import warp as mmm
from talkmesh.mmm.closures import bilabial_segments
from talkmesh.mmm.phones import normalized, phone_class
from talkmesh.mmm.trajectory import segment_cores

LIP_POINTS = OUTER_LIP + INNER_LIP
INNER_UPPER = (31, 32, 33)
INNER_LOWER = (35, 36, 37)
OUTER_UPPER_MIDDLE, OUTER_LOWER_MIDDLE = 21, 27
CLOSED_GAP_FRACTION = 0.025
"""Without a corpus to learn from (`corpus_closure_thresholds`), lips count as closed when the inner-lip gap is
at most this fraction of the mouth width (1.5 px at the demo's 320x240, chosen on the demo's seed 0)."""
CLOSED_OPENING_FRACTION = 0.15
"""Lips count as closed when the inner-lip gap is at most the corpus's closed gap plus this fraction of its
mouth opening: medians over the core frames of its /p b m/ and of its open vowels, the closed gap and the open
one measured as the side being judged is (`corpus_closure_thresholds`). A definition, not a fit: on the
demo's seed 0 it puts the synthesized side's threshold at 1.63 px (`CLOSED_GAP_FRACTION`: 1.47) and the true
side's at 1.37, and every closure counted closed before still is; on another speaker it follows that
speaker's own closed lips and opening."""
CORE_FRACTION = 1 / 3
"""The central part of each phone segment the closed and open gaps are taken from (at least one frame)."""
MAX_LAG_FRAMES = 5


def to_analysis_pixels(points, from_size, to_size):
    """Points of a ``from_size`` image in a ``to_size`` image (pixel centres as `cv2.resize` maps them). (..., 2)"""
    points = np.asarray(points, np.float64)
    scale = np.array(to_size, np.float64) / np.array(from_size, np.float64)
    return (points + 0.5) * scale - 0.5


def _apply_inverse(homography, points):
    """``H^-1 p`` of (n, 2) points."""
    mapped = np.c_[points, np.ones(len(points))] @ np.linalg.inv(homography).T
    return mapped[:, :2] / mapped[:, 2:]


def register_first_frame(template, frame, face_mask, start):
    """Homography ``W`` with ``frame(W p) ≈ template(p)`` on the face mask (ECC), started from ``start``.

    Parameters
    ----------
    template, frame : (H, W, 3) uint8
        The corpus's first stabilized frame and a render's first frame, at the analysis size.
    face_mask : (H, W) bool
    start : (3, 3) float

    Returns
    -------
    (3, 3) float64
    """
    grey = [cv2.cvtColor(image, cv2.COLOR_BGR2GRAY).astype(np.float32) for image in (template, frame)]
    criteria = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 200, 1e-6)
    _, warp = cv2.findTransformECC(grey[0], grey[1], np.asarray(start, np.float32), cv2.MOTION_HOMOGRAPHY,
                                   criteria, face_mask.astype(np.uint8), 3)
    return warp.astype(np.float64) / warp[2, 2]


def true_render_in_crop(truth, video_path, template, face_mask, box, reference_points):
    """The true render of a held-out sentence in the corpus's stabilized frame: mouth crops and feature points.

    Parameters
    ----------
    truth : mapping
        The sentence's truth npz: ``homography (T, 3, 3)``, ``points (T, 48, 2)``, ``image_size (2,)``.
    video_path : str or Path
        Its true render.
    template : (H, W, 3) uint8
        The corpus's first stabilized frame (analysis size).
    face_mask : (H, W) bool
        The stabilize stage's head mask; the mouth box is left out of the registration.
    box : (4,) int
        The mouth box ``x0, y0, x1, y1``.
    reference_points : (48, 2) float
        The feature points of the corpus's first frame, in analysis pixels.

    Returns
    -------
    crops : (T, h, w, 3) float32
        BGR in [0, 1].
    points : (T, 48, 2) float64
        The true points in crop pixels.
    """
    size = (template.shape[1], template.shape[0])
    full = tuple(int(v) for v in truth["image_size"])
    homographies = homography_fit.scale_homographies(truth["homography"], full, size)
    frames = [cv2.resize(frame, size, interpolation=cv2.INTER_AREA) for _, _, frame in VideoReader(video_path)]
    true_points = to_analysis_pixels(truth["points"], full, size)
    start, _ = cv2.findHomography(np.asarray(reference_points, np.float64), true_points[0], 0)
    mask = np.asarray(face_mask, bool).copy()
    x0, y0, x1, y1 = (int(v) for v in box)
    mask[y0:y1, x0:x1] = False
    align = register_first_frame(template, frames[0], mask, start)
    count = min(len(frames), len(true_points))
    crops = np.empty((count, y1 - y0, x1 - x0, 3), np.float32)
    points = np.empty((count, true_points.shape[1], 2))
    for index in range(count):
        homography = homographies[index] @ align
        still = stabilize.stabilize_frame(frames[index], homography)
        crops[index] = morphable.to_float_image(np.ascontiguousarray(face_regions.crop_box(still, box)))
        points[index] = _apply_inverse(homography, true_points[index]) - [x0, y0]
    return crops, points


def carried_lip_points(model, alpha, reference_points):
    """Where the synthesized flow puts the reference frame's lip points: ``p + C^s(q)``.

    ``q`` is ``p`` itself, except for the inner-lip points of the upper and lower lip, whose flow is sampled
    halfway into their own lip (towards the outer contour's middle point): in the closed reference mouth the
    two inner contours lie within a pixel of each other, so sampled on the contour both would follow the same
    (blended) motion and never part.

    Parameters
    ----------
    model : MorphableModel
    alpha : (T, Ks) float
        Shape coordinates per frame.
    reference_points : (48, 2) float
        Feature points of the reference frame, in crop pixels.

    Returns
    -------
    (T, 48, 2) float64
        Only the lip points (`LIP_POINTS`) are carried; the others stay where they are.
    """
    reference = np.asarray(reference_points, np.float64)
    samples = reference.copy()
    upper = 0.5 * (reference[OUTER_UPPER_MIDDLE] - reference[INNER_LIP_UPPER_MIDDLE])
    lower = 0.5 * (reference[OUTER_LOWER_MIDDLE] - reference[INNER_LIP_LOWER_MIDDLE])
    samples[list(INNER_UPPER)] += upper
    samples[list(INNER_LOWER)] += lower
    lips = list(LIP_POINTS)
    map_x = samples[lips, 0].astype(np.float32)[:, None]
    map_y = samples[lips, 1].astype(np.float32)[:, None]
    out = np.repeat(reference[None], len(alpha), axis=0)
    for frame, coordinates in enumerate(np.asarray(alpha)):
        field = mmm.synthetic_flow(model, coordinates)
        moved = [cv2.remap(np.ascontiguousarray(field[..., c]), map_x, map_y, cv2.INTER_LINEAR,
                           borderMode=cv2.BORDER_REPLICATE)[:, 0] for c in range(2)]
        out[frame, lips] = reference[lips] + np.stack(moved, axis=1)
    return out


def ssim(image, truth, mask):
    """Mean SSIM (grey, 7x7 Gaussian windows, sigma 1.5) of a float image against the truth over a mask."""
    a = cv2.cvtColor(np.float32(image), cv2.COLOR_BGR2GRAY).astype(np.float64)
    b = cv2.cvtColor(np.float32(truth), cv2.COLOR_BGR2GRAY).astype(np.float64)
    c1, c2 = 0.01 ** 2, 0.03 ** 2

    def blur(x):
        return cv2.GaussianBlur(x, (7, 7), 1.5)

    mu_a, mu_b = blur(a), blur(b)
    var_a, var_b, cov = blur(a * a) - mu_a ** 2, blur(b * b) - mu_b ** 2, blur(a * b) - mu_a * mu_b
    value = ((2 * mu_a * mu_b + c1) * (2 * cov + c2)) / ((mu_a ** 2 + mu_b ** 2 + c1) * (var_a + var_b + c2))
    return float(value[np.asarray(mask, bool)].mean())


def mouth_width_px(points):
    """Corner-to-corner width of the outer lip contour in the frontal (x, y) plane: (..., 48, 2) image points or
    (..., 48, 3) mesh vertices give (...) widths (a float for one set of points)."""
    points = np.asarray(points, np.float64)
    width = np.linalg.norm(points[..., MOUTH_CORNERS[0], :2] - points[..., MOUTH_CORNERS[1], :2], axis=-1)
    return float(width) if width.ndim == 0 else width


def closures_closed(gap, true_gap, frame_phones, threshold_px, true_threshold_px=None):
    """Of the /p b m/ segments where the true lips close, how many the synthesized lips close in.

    A segment is widened by a frame on either side (a closure shorter than a frame falls between frames).
    ``threshold_px`` judges the synthesized gap, ``true_threshold_px`` (default: the same) the true one.

    Returns
    -------
    closed : int
    closures : int
        Segments whose true gap reaches ``true_threshold_px`` or below.
    """
    true_threshold_px = threshold_px if true_threshold_px is None else true_threshold_px
    closed = closures = 0
    for start, stop in bilabial_segments(frame_phones):
        lo, hi = max(start - 1, 0), min(stop + 1, len(gap), len(true_gap))
        if hi <= lo or true_gap[lo:hi].min() > true_threshold_px:
            continue
        closures += 1
        closed += int(gap[lo:hi].min() <= threshold_px)
    return closed, closures


def closure_and_open_frames(frame_phones):
    """The core frames (`CORE_FRACTION` of each segment) of the /p b m/ and of the open vowels of a phone sequence.

    Parameters
    ----------
    frame_phones : (T,) str

    Returns
    -------
    closed, opened : (T,) bool
    """
    labels = [normalized(label) for label in frame_phones]
    core = segment_cores(labels, CORE_FRACTION)
    classes = np.array([phone_class(label) or "" for label in labels])
    return core & (classes == "bilabial"), core & (classes == "open_vowel")


def closure_threshold(closed_gaps, open_gaps, source):
    """The closed-lip threshold of one way of measuring the inner-lip gap, from a corpus's own frames.

    Parameters
    ----------
    closed_gaps, open_gaps : (n,) and (m,) float
        Inner-lip gaps (px) at the corpus's /p b m/ and open-vowel core frames (`closure_and_open_frames`).
    source : str
        What they were measured on, for the error message.

    Returns
    -------
    dict
        ``closed_gap_px`` and ``open_gap_px`` (medians) and ``threshold_px``: the closed gap plus
        `CLOSED_OPENING_FRACTION` of the opening from it to the open one.

    Raises
    ------
    InputError
        If the corpus has no /p b m/ or no open vowel, or its open vowels are not more open than its closures.
    """
    if len(closed_gaps) == 0 or len(open_gaps) == 0:
        raise InputError(source, "has no /p b m/ or no open-vowel frame to learn the closed-lip gap from",
                         "give the corpus sentences with both (any few sentences of English have)")
    closed, opened = float(np.median(closed_gaps)), float(np.median(open_gaps))
    if opened <= closed:
        raise InputError(source, f"opens the lips no wider on open vowels ({opened:.2f} px) than on /p b m/ "
                         f"({closed:.2f} px)", "check the corpus's alignment and its mouth crop")
    return {"closed_gap_px": closed, "open_gap_px": opened,
            "threshold_px": closed + CLOSED_OPENING_FRACTION * (opened - closed)}


def corpus_closure_thresholds(model, parameters, frame_phones, reference_points, true_points=None):
    """The closed-lip thresholds learnt from a corpus: for the synthesized lips and for the true ones.

    The synthesized lips are judged on the scale they are measured on: the lip points carried by the MMM
    flow (`carried_lip_points`) of the corpus's own analysed frames, which is as closed as this model draws
    the corpus's closures (the reference frame's gap is its floor). The true lips are judged on the corpus's
    true points, measured as a held-out sentence's are. Neither reads a held-out sentence.

    Parameters
    ----------
    model : MorphableModel
    parameters : (T, Ks + Kt) float
        The corpus frames' analysed MMM parameters.
    frame_phones : (T,) str
        The corpus's phone of each frame (its alignment).
    reference_points : (48, 2) float
        The corpus reference frame's points, in crop pixels.
    true_points : (T, 48, 2) float, optional
        The corpus's true points in crop pixels (the demo's truth).

    Returns
    -------
    dict
        ``closure_threshold_px``, ``closed_gap_px``, ``open_gap_px`` (synthesized side) and, with
        ``true_points``, ``true_closure_threshold_px``, ``true_closed_gap_px``, ``true_open_gap_px``.
    """
    closed, opened = closure_and_open_frames(frame_phones)
    count = min(len(parameters), len(closed))
    picked = np.flatnonzero((closed | opened)[:count])
    alpha = model.split(np.asarray(parameters)[picked])[0]
    gap = inner_gap_px(carried_lip_points(model, alpha, reference_points))
    learnt = closure_threshold(gap[closed[picked]], gap[opened[picked]], "the corpus's analysed mouth")
    out = {"closure_threshold_px": learnt["threshold_px"], "closed_gap_px": learnt["closed_gap_px"],
           "open_gap_px": learnt["open_gap_px"]}
    if true_points is not None:
        count = min(len(true_points), len(closed))
        true_gap = inner_gap_px(np.asarray(true_points)[:count])
        learnt = closure_threshold(true_gap[closed[:count]], true_gap[opened[:count]], "the corpus's true lips")
        out.update(true_closure_threshold_px=learnt["threshold_px"], true_closed_gap_px=learnt["closed_gap_px"],
                   true_open_gap_px=learnt["open_gap_px"])
    return out


def measure_closure_thresholds(morphable_path, analysis_paths, labels_path, info_path, points_path, motion_path,
                               corpus_truth_path=None):
    """`corpus_closure_thresholds` of the workflow's corpus files.

    Parameters
    ----------
    morphable_path : str or Path
    analysis_paths : list of str or Path
        The corpus's MMM analysis chunks.
    labels_path : str or Path
        Its frame phones (``results/corpus/frame_phones.tsv``).
    info_path, points_path, motion_path : str or Path
        Its info (sizes), the 48 points of its first frame (source pixels) and its head motion (mouth box).
    corpus_truth_path : str or Path, optional
        The demo's truth of the corpus (``results/demo/truth/corpus.npz``), for the true lips' threshold.

    Returns
    -------
    dict
    """
    import json
    from pathlib import Path

    from talkmesh.io.records import read_npz
    from talkmesh.io.textgrid import read_frame_labels
    from talkmesh.mmm.synthesis import read_analysis
    from talkmesh.tracking.point_sets import load_points

    model = morphable.load_model(morphable_path)
    parameters, _ = read_analysis(analysis_paths)
    info = json.loads(Path(info_path).read_text(encoding="utf-8"))
    box = np.asarray(read_npz(motion_path, "estimate the head motion again", keys=("mouth_box",))["mouth_box"])
    size = tuple(info["analysis_size"])
    reference = to_analysis_pixels(load_points(points_path), info["source_size"], size) - box[:2]
    true_points = None
    if corpus_truth_path is not None:
        truth = read_npz(corpus_truth_path, "rebuild the demo", keys=("homography", "points", "image_size"))
        full = tuple(int(v) for v in truth["image_size"])
        homographies = homography_fit.scale_homographies(truth["homography"], full, size)
        points = to_analysis_pixels(truth["points"], full, size)
        true_points = np.stack([_apply_inverse(h, p) for h, p in zip(homographies, points)]) - box[:2]
    return corpus_closure_thresholds(model, parameters, read_frame_labels(labels_path), reference, true_points)


def lag_frames(opening, true_opening, max_lag=MAX_LAG_FRAMES):
    """The shift (frames) of ``opening`` against ``true_opening`` with the highest correlation.

    Positive: the synthesized opening comes later than the true one. Both (T,) float.
    """
    a = np.asarray(opening, np.float64)
    b = np.asarray(true_opening, np.float64)
    count = min(len(a), len(b))
    a, b = a[:count] - a[:count].mean(), b[:count] - b[:count].mean()
    best, best_score = 0, -np.inf
    for lag in range(-max_lag, max_lag + 1):
        x, y = (a[lag:], b[:count - lag]) if lag >= 0 else (a[:count + lag], b[-lag:])
        score = float(np.dot(x, y) / (np.linalg.norm(x) * np.linalg.norm(y) + 1e-12))
        if score > best_score:
            best, best_score = lag, score
    return best


def sequence_metrics(model, crops, alpha, true_crops, true_points, reference_points, frame_phones,
                     closure_thresholds=None, points=None):
    """The measures of one synthesized mouth sequence against the truth.

    Parameters
    ----------
    model : MorphableModel
    crops : (T, h, w, 3) uint8 or float
        The synthesized mouth crops (the workflow's mouth video).
    alpha : (T, Ks) float or None
        The shape coordinates they were rendered from (unused with ``points``).
    true_crops : (T', h, w, 3) float32
    true_points : (T', 48, 2) float
        True points in crop pixels.
    reference_points : (48, 2) float
        The corpus reference frame's points in crop pixels.
    frame_phones : (T',) str
        The true phone of each frame.
    closure_thresholds : dict, optional
        `corpus_closure_thresholds` of the corpus (without: `CLOSED_GAP_FRACTION` of the mouth width, both sides).
    points : (T, 48, 2) float, optional
        Where the synthesized lips are, in crop pixels, measured on the crops themselves (a real speaker's: the
        landmark detector on them, as on his video); without: `carried_lip_points` of ``alpha``.

    Returns
    -------
    dict
        Flat figures (see the module docstring) and ``frames``, ``closures``.
    """
    count = min(len(crops), len(true_crops), len(alpha if points is None else points))
    mask = model.mask
    psnr, similarity = [], []
    for index in range(count):
        image = morphable.to_float_image(crops[index])
        psnr.append(morphable.psnr_db(image, true_crops[index], mask))
        similarity.append(ssim(image, true_crops[index], mask))
    if points is None:
        points = carried_lip_points(model, np.asarray(alpha)[:count], reference_points)
    points = np.asarray(points)[:count]
    width = mouth_width_px(reference_points)
    lips = list(LIP_POINTS)
    error = np.linalg.norm(points[:, lips] - np.asarray(true_points)[:count, lips], axis=-1)
    gap, true_gap = inner_gap_px(points), inner_gap_px(np.asarray(true_points)[:count])
    threshold = true_threshold = CLOSED_GAP_FRACTION * width
    if closure_thresholds is not None:
        threshold = closure_thresholds["closure_threshold_px"]
        true_threshold = closure_thresholds.get("true_closure_threshold_px", threshold)
    closed, closures = closures_closed(gap, true_gap, list(frame_phones)[:count], threshold, true_threshold)
    return {"mouth_psnr_db": float(np.mean(psnr)), "mouth_ssim": float(np.mean(similarity)),
            "lip_landmark_error_percent": float(100 * error.mean() / width),
            "lip_landmark_error_p95_percent": float(100 * np.percentile(error, 95) / width),
            "mouth_opening_correlation": float(np.corrcoef(gap, true_gap)[0, 1]) if count > 2 else 0.0,
            "closures_closed_fraction": float(closed / closures) if closures else 1.0,
            "closures": int(closures), "lag_frames": int(lag_frames(gap, true_gap)), "frames": int(count)}


def measure_utterance(truth_path, render_path, stabilized_path, motion_path, info_path, points_path,
                      morphable_path, synthesized, face_path=None, closure_thresholds=None):
    """Every synthesized version of one held-out sentence against its true render.

    Parameters
    ----------
    truth_path, render_path : str or Path
        The sentence's truth npz and true render (``results/demo/truth/heldout/<utt>.npz``, ``.../video.mp4``).
    stabilized_path, motion_path, info_path : str or Path
        The corpus's stabilized video (its first frame is the registration template), head motion (mask, mouth
        box) and info (source and analysis sizes).
    points_path : str or Path
        The 48 points of the corpus's first frame (the clicks), in source pixels.
    morphable_path : str or Path
    synthesized : dict of str to (mouth video path, parameters npz path)
        Per version name (``"trajectory"``, ``"viseme_lookup"``), what the workflow synthesized.
    face_path : str or Path, optional
        The pasted face video, measured in the mouth mask too (``face_mouth_psnr_db``).
    closure_thresholds : dict, optional
        `measure_closure_thresholds` of the corpus: the closures are judged by them, and they are written
        beside the figures.

    Returns
    -------
    dict
        ``{name}_{measure}`` for every version and measure, ``frames``, ``closures``.
    """
    import json

    from talkmesh.io.records import read_npz
    from talkmesh.tracking.point_sets import load_points

    model = morphable.load_model(morphable_path)
    truth = read_npz(truth_path, "rebuild the demo")
    motion = read_npz(motion_path, "estimate the head motion again")
    info = json.loads(open(info_path, encoding="utf-8").read())
    reference = to_analysis_pixels(load_points(points_path), info["source_size"], info["analysis_size"])
    template = next(iter(VideoReader(stabilized_path)))[2]
    box = np.asarray(motion["mouth_box"])
    true_crops, true_points = true_render_in_crop(truth, render_path, template, motion["mask"], box, reference)
    reference = reference - box[:2]
    figures = {}
    for name, (mouth_path, parameters_path) in synthesized.items():
        crops = np.stack([frame for _, _, frame in VideoReader(mouth_path)])
        parameters = read_npz(parameters_path, "synthesize this mouth again")["parameters"]
        measured = sequence_metrics(model, crops, model.split(parameters)[0], true_crops, true_points, reference,
                                    truth["frame_phone"], closure_thresholds)
        figures["frames"], figures["closures"] = measured.pop("frames"), measured.pop("closures")
        figures.update({f"{name}_{key}": value for key, value in measured.items()})
    if face_path is not None:
        x0, y0, x1, y1 = (int(v) for v in box)
        psnr = [morphable.psnr_db(morphable.to_float_image(frame[y0:y1, x0:x1]), true_crops[index], model.mask)
                for index, _, frame in VideoReader(face_path) if index < len(true_crops)]
        figures["face_mouth_psnr_db"] = float(np.mean(psnr))
    return figures | dict(closure_thresholds or {})


def summarize(per_utterance):
    """Frame-weighted means over sentences (closure fractions weighted by closures), and the largest lag.

    Parameters
    ----------
    per_utterance : list of dict
        `measure_utterance` figures.

    Returns
    -------
    dict
    """
    frames = np.array([figures["frames"] for figures in per_utterance], float)
    closures = np.array([figures["closures"] for figures in per_utterance], float)
    out = {}
    for key in per_utterance[0]:
        values = [figures[key] for figures in per_utterance]
        if key in ("frames", "closures"):
            out[key] = int(np.sum(values))
        elif key.endswith("closures_closed_fraction"):
            out[key] = float(np.average(values, weights=closures)) if closures.sum() else 1.0
        elif key.endswith("lag_frames"):
            out[key.replace("lag_frames", "lag_frames_max_abs")] = int(np.max(np.abs(values)))
            out[key] = float(np.average(values, weights=frames))
        else:
            out[key] = float(np.average(values, weights=frames))
    return out
