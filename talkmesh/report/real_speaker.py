"""Measures of a real speaker's test sentences, where there is no 3D truth: each sentence's speech animation and
synthesized mouth against the real video of that sentence.

A test sentence is an utterance (its audio and transcript) whose real video is also a drive video of the same
name. The independent estimate of what his lips did is a face landmark detector run on every frame of that video
(:func:`talkmesh.tracking.landmarks.detect_face_points`), never the workflow's own tracks:

- **speech animation**: the inner-lip gap of the speech meshes (upper minus lower inner-lip middle feature vertex,
  along the mesh's y) against the detector's inner-lip gap in the video, as a correlation at lag 0 and the lag
  (frames of the video) of the best correlation, and the meshes' mouth width (outer lip corners) against the
  detector's, for lips that round and spread with his; beside it the same for the drive-path animation of the
  video, for the mean-viseme baseline (each frame the mean corpus-animation weights of its viseme) and the speech
  animation's correlation with the drive path (lip opening, and the example weights averaged over the examples that
  move);
- **tracking**: the workflow's 48 tracked points of the video against the detector's, in % of the inter-ocular
  distance (outer eye corners);
- **synthesized mouth**: the sentence's real video brought into the corpus's stabilized frame (as the stabilize
  stage brings in another take of the corpus), cropped to the mouth box and measured
  against the synthesized mouth with :func:`talkmesh.report.mouth_metrics.sequence_metrics`. The detector measures
  both sides: the real video, and the synthesized mouth pasted onto the corpus head as ``face.mp4`` shows it
  (:func:`talkmesh.mmm.paste.pasted_frames`). So lip distances, openings and closures compare one instrument's
  readings, and the closed-lip threshold is learnt from the same detector on the corpus's own stabilized frames
  (:func:`detected_closure_thresholds`). (The lip points carried by the MMM flow, which the demo's measures use
  beside its true points, follow only 38 % of the detector's inner-lip gap on GRID s1's analysed corpus frames,
  correlation 0.81: the flow does not open the inner lips as far as the picture does.)

The meshes and the mouth video run at the speech frame rate, the video at its own: every signal is taken at the
video's frame times, by linear interpolation (weights) or the nearest frame (images).
"""
import numpy as np

from talkmesh.core.features import EYE_OUTER_CORNERS, INNER_LIP_LOWER_MIDDLE, INNER_LIP_UPPER_MIDDLE
from talkmesh.report.metrics import mean_viseme_meshes
from talkmesh.report.mouth_metrics import (
    MAX_LAG_FRAMES,
    closure_and_open_frames,
    closure_threshold,
    closures_closed,
    inner_gap_px,
    mouth_width_px,
)

MOVING_WEIGHT_STD = 1e-3  # an example whose weight varies less than this over a sentence is left out of the mean


def frame_landmarks(frames):
    """The detector's 48 points on each of some BGR frames ((H, W, 3) uint8).

    Returns
    -------
    (T, 48, 2) float64
        Pixels of the frames, pixel centres at integers; NaN on frames where no face was found.
    """
    from talkmesh.tracking.landmarks import detect_face_points

    points = []
    for frame in frames:
        found = detect_face_points(frame)
        points.append(np.full((48, 2), np.nan) if found is None else found)
    return np.stack(points)


def video_landmarks(video_path):
    """The detector's 48 points on every frame of a video: (T, 48, 2) float64, as :func:`frame_landmarks`."""
    from talkmesh.io.video import VideoReader

    return frame_landmarks(frame for _, _, frame in VideoReader(video_path))


def at_times(values, fps, times_s):
    """Per-frame values (frame ``i`` at ``i / fps``) taken at other times, linearly interpolated, held at the ends.

    Parameters
    ----------
    values : (T, ...) float
    fps : float
    times_s : (S,) float

    Returns
    -------
    (S, ...) float64
    """
    values = np.asarray(values, np.float64)
    frames = np.clip(np.asarray(times_s, np.float64) * fps, 0, len(values) - 1)
    low = np.floor(frames).astype(int)
    high = np.minimum(low + 1, len(values) - 1)
    share = (frames - low).reshape((-1,) + (1,) * (values.ndim - 1))
    return values[low] * (1 - share) + values[high] * share


def frame_times_s(count, fps):
    """(count,) the times of a video's frames, the first at 0."""
    return np.arange(count) / float(fps)


def blended_handles(weights, examples, handles, reference):
    """The 48 feature vertices of meshes blended from example weights.

    Parameters
    ----------
    weights : (T, k) float
        Example weights per frame (the reference's weight is ignored: its offset is zero).
    examples : (k, n, 3) float
        The example meshes, the reference among them.
    handles : (48,) int
        The feature vertex ids, in tracking-point order.
    reference : int
        The neutral example.

    Returns
    -------
    (T, 48, 3) float64
        Mesh units, y up.
    """
    examples = np.asarray(examples, np.float64)
    neutral = examples[reference, np.asarray(handles)]                                   # (48, 3)
    offsets = examples[:, np.asarray(handles)] - neutral                                 # (k, 48, 3)
    return neutral + np.tensordot(np.asarray(weights, np.float64), offsets, axes=1)


def handles_inner_gap(vertices):
    """(T,) upper minus lower inner-lip middle feature vertex along y of (T, 48, 3) feature vertices (mesh units;
    y up), so an open mouth is positive."""
    return vertices[:, INNER_LIP_UPPER_MIDDLE, 1] - vertices[:, INNER_LIP_LOWER_MIDDLE, 1]


def correlation(a, b):
    """Pearson correlation of two (T,) signals over the frames where both are finite; 0 when either is constant."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    keep = np.isfinite(a) & np.isfinite(b)
    if keep.sum() < 3 or np.ptp(a[keep]) == 0 or np.ptp(b[keep]) == 0:  # ptp: a constant's std can round above 0
        return 0.0
    return float(np.corrcoef(a[keep], b[keep])[0, 1])


def best_lag(a, b, max_lag=MAX_LAG_FRAMES):
    """The shift (frames) of ``a`` against ``b`` with the highest correlation; positive: ``a`` comes later."""
    scores = {}
    for lag in range(-max_lag, max_lag + 1):
        x, y = (a[lag:], b[:len(b) - lag]) if lag >= 0 else (a[:len(a) + lag], b[-lag:])
        scores[lag] = correlation(x, y)
    return max(scores, key=lambda lag: (scores[lag], -abs(lag)))


def lip_figures(name, vertices, video_gap, video_width):
    """How one animation's lips follow the detector's on the video, at the video's (S,) frames.

    ``{name}_opening_correlation`` (lag 0) and ``{name}_opening_lag_frames`` of the meshes' inner-lip gap against
    the video's ``video_gap``; ``{name}_width_correlation`` of the meshes' mouth width against ``video_width`` (lips
    rounding and spreading with his). ``vertices`` (S, 48, 3) are the animation's feature vertices at the video's
    frames (:func:`blended_handles`).
    """
    opening = handles_inner_gap(vertices)
    return {f"{name}_opening_correlation": correlation(opening, video_gap),
            f"{name}_opening_lag_frames": int(best_lag(opening, video_gap)),
            f"{name}_width_correlation": correlation(mouth_width_px(vertices), video_width)}


def weight_correlation(weights, other):
    """The mean, over the examples whose weight moves in either, of the per-example correlation of two (S, k)
    weight sequences at the same frames."""
    weights, other = np.asarray(weights, np.float64), np.asarray(other, np.float64)
    moving = (weights.std(axis=0) > MOVING_WEIGHT_STD) | (other.std(axis=0) > MOVING_WEIGHT_STD)
    values = [correlation(weights[:, k], other[:, k]) for k in np.flatnonzero(moving)]
    return float(np.mean(values)) if values else 0.0


def mesh_closure_threshold(corpus_weights, corpus_phones, examples, handles, reference):
    """The closed-lip threshold of the meshes' inner-lip gap, learnt from the corpus animation's own meshes.

    The gap (:func:`handles_inner_gap`) of the corpus animation's frames at the core of its /p b m/ and of its open
    vowels (:func:`talkmesh.report.mouth_metrics.closure_and_open_frames`) gives the threshold, as the detector's is
    learnt from the corpus video (:func:`talkmesh.report.mouth_metrics.closure_threshold`; ``_px`` there: mesh
    units here). corpus_weights (C, k) float, corpus_phones (C,) str, examples (k, n, 3); returns that dict.
    """
    closed, opened = closure_and_open_frames(corpus_phones)
    gap = handles_inner_gap(blended_handles(corpus_weights, examples, handles, reference))
    return closure_threshold(gap[closed], gap[opened], "the corpus animation's meshes")


def speech_against_video(speech_weights, speech_fps, speech_phones, video_points, video_fps, examples, handles,
                         reference, corpus_weights, corpus_phones, drive_weights=None, video_phones=None,
                         closure_threshold_px=None):
    """The speech animation of one test sentence against the detector on its real video.

    Parameters
    ----------
    speech_weights : (T, k) float
        The utterance's example weights (speech meshes) at ``speech_fps``.
    speech_phones : (T,) str
        Its phone per frame (the utterance's alignment).
    video_points : (S, 48, 2) float
        The detector's points on the video's frames (NaN where no face).
    video_fps : float
    examples : (k, n, 3) float
    handles : (48,) int
    reference : int
        The examples' neutral mesh.
    corpus_weights : (C, k) float
        The corpus animation's weights; with ``corpus_phones`` (C,) str, for the mean-viseme baseline.
    drive_weights : (S, k) float, optional
        The drive path's weights for the same video.
    video_phones : (S,) str, optional
        The phone at each video frame; with ``closure_threshold_px``, the detector's closed-lip threshold
        (:func:`detected_closure_thresholds`), the /p b m/ closures are counted: of those where his lips close on
        the video, how many each animation's meshes close in (:func:`talkmesh.report.mouth_metrics.closures_closed`,
        the meshes judged by :func:`mesh_closure_threshold`).

    Returns
    -------
    dict
        Flat figures: ``speech_``, ``mean_viseme_`` and ``drive_opening_correlation`` / ``_lag_frames`` /
        ``_width_correlation`` (:func:`lip_figures`),
        ``speech_vs_drive_opening_correlation``, ``speech_vs_drive_weight_correlation``, ``frames``; with the
        phones and threshold also ``<animation>_closures_closed_fraction`` and ``<animation>_closures``, and
        ``mesh_closure_threshold``.
    """
    video_gap, video_width = inner_gap_px(video_points), mouth_width_px(video_points)
    times = frame_times_s(len(video_points), video_fps)
    speech = at_times(speech_weights, speech_fps, times)
    viseme = at_times(mean_viseme_meshes(corpus_weights, corpus_phones, speech_phones), speech_fps, times)
    animations = {"speech": blended_handles(speech, examples, handles, reference),
                  "mean_viseme": blended_handles(viseme, examples, handles, reference)}
    figures = {**lip_figures("speech", animations["speech"], video_gap, video_width),
               **lip_figures("mean_viseme", animations["mean_viseme"], video_gap, video_width)}
    if drive_weights is not None:
        drive = np.asarray(drive_weights, np.float64)[:len(times)]
        animations["drive"] = blended_handles(drive, examples, handles, reference)
        count = min(len(drive), len(speech))
        figures.update(lip_figures("drive", animations["drive"], video_gap[:len(drive)], video_width[:len(drive)]))
        figures["speech_vs_drive_opening_correlation"] = correlation(handles_inner_gap(animations["speech"][:count]),
                                                                     handles_inner_gap(animations["drive"][:count]))
        figures["speech_vs_drive_weight_correlation"] = weight_correlation(speech[:count], drive[:count])
    if video_phones is not None and closure_threshold_px is not None:
        threshold = mesh_closure_threshold(corpus_weights, corpus_phones, examples, handles, reference)["threshold_px"]
        figures["mesh_closure_threshold"] = threshold
        for name, vertices in animations.items():
            closed, closures = closures_closed(handles_inner_gap(vertices), video_gap[:len(vertices)],
                                               list(video_phones)[:len(vertices)], threshold, closure_threshold_px)
            figures[f"{name}_closures_closed_fraction"] = float(closed / closures) if closures else 1.0
            figures[f"{name}_closures"] = int(closures)
    figures["frames"] = len(times)
    return figures


def tracking_against_landmarks(tracked, detected):
    """The workflow's tracked points against the detector's on the same frames.

    Parameters
    ----------
    tracked, detected : (T, 48, 2) float
        Pixels; ``detected`` NaN where no face was found (those frames are left out).

    Returns
    -------
    dict
        ``track_landmark_distance_percent_iod`` (mean over points and frames), its 95th percentile, ``_px``.
    """
    count = min(len(tracked), len(detected))
    tracked, detected = np.asarray(tracked, np.float64)[:count], np.asarray(detected, np.float64)[:count]
    found = np.isfinite(detected).all(axis=(1, 2))
    distance = np.linalg.norm(tracked[found] - detected[found], axis=-1)
    iod = np.linalg.norm(detected[found][:, EYE_OUTER_CORNERS[0]] - detected[found][:, EYE_OUTER_CORNERS[1]], axis=-1)
    percent = 100 * distance / iod[:, None]
    return {"track_landmark_distance_px": float(distance.mean()),
            "track_landmark_distance_percent_iod": float(percent.mean()),
            "track_landmark_distance_p95_percent_iod": float(np.percentile(percent, 95)),
            "track_landmark_frames": int(found.sum())}


def _count_of(key):
    """The per-sentence count a share is weighted by in :func:`summarize` (None: the sentence's frames)."""
    if key.startswith("alignment_"):
        return "alignment_word_boundaries"
    if key.endswith("_closures_closed_fraction"):
        return key.removesuffix("_closed_fraction")
    return None


def summarize(per_sentence):
    """Frame-weighted means over the test sentences, and the worst sentence of each correlation and distance.

    Counts are summed over the sentences, and a largest value (``_max_ms``) is the largest of them. A share of
    /p b m/ closures closed is weighted by the closures (a sentence without any does not count), the alignment's
    figures (``alignment_``, on the sentences that have a known word timing) by their word boundaries.

    Parameters
    ----------
    per_sentence : dict of str to dict
        Figures per sentence name.

    Returns
    -------
    dict
    """
    names = sorted(per_sentence)
    frames = np.array([per_sentence[name]["frames"] for name in names], float)
    out = {"sentences": len(names), "frames": int(frames.sum())}
    for key in dict.fromkeys(key for name in names for key in per_sentence[name]):
        if key == "frames":
            continue
        having = [index for index, name in enumerate(names) if key in per_sentence[name]]
        values = np.array([per_sentence[names[index]][key] for index in having], float)
        if key == "alignment_word_boundaries" or key.endswith("_closures"):
            out[key] = int(values.sum())
            continue
        if key.endswith("lag_frames"):
            out[key + "_max_abs"] = int(np.max(np.abs(values)))
            continue
        if key.endswith("_max_ms"):
            out[key] = float(values.max())
            continue
        count = _count_of(key)
        weights = (frames[having] if count is None
                   else np.array([per_sentence[names[index]][count] for index in having], float))
        if not weights.any():
            continue  # no closures in any sentence: nothing to measure
        out[key] = float(np.average(values, weights=weights))
        if key.endswith("correlation") or "_within_" in key:
            out[key + "_worst"] = float(values.min())
        elif "distance" in key:
            out[key + "_worst"] = float(values.max())
    return out


def real_video_in_crop(video_path, template, face_mask, box, video_points):
    """A real video of a test sentence in the corpus's stabilized frame: mouth crops and the detector's points.

    The video is brought in as the stabilize stage brings in each take of the corpus
    (:func:`talkmesh.corpus.stabilize.estimate_head_motion` with the corpus's first frame as the reference and the
    video as a second take): its first frame by the similarity taking the reference's face box onto its own, its
    other frames by dense flow in the corpus's head mask against that frame. (An ECC homography of the first frame
    on the head mask, which serves the studio's renders, diverged on GRID's flat forehead: a scale of 400.)

    Parameters
    ----------
    video_path : str or Path
    template : (H, W, 3) uint8
        The corpus's first stabilized frame (analysis size), which is its first frame.
    face_mask : (H, W) bool
        The corpus's head mask.
    box : (4,) int
        The mouth box ``x0, y0, x1, y1``.
    video_points : (T, 48, 2) float
        The detector's points on the video, in its own pixels (NaN where no face).

    Returns
    -------
    crops : (T, h, w, 3) float32
        BGR in [0, 1].
    points : (T, 48, 2) float64
        The detector's points in crop pixels (NaN where no face).
    """
    import itertools

    import cv2

    from talkmesh.corpus import face_regions, stabilize
    from talkmesh.io.video import VideoReader
    from talkmesh.mmm.morphable import to_float_image
    from talkmesh.report.mouth_metrics import _apply_inverse, to_analysis_pixels

    size = (template.shape[1], template.shape[0])
    source = [frame for _, _, frame in VideoReader(video_path)]
    full = (source[0].shape[1], source[0].shape[0])
    frames = [cv2.resize(frame, size, interpolation=cv2.INTER_AREA) for frame in source]
    motion = stabilize.estimate_head_motion(itertools.chain([template], frames), np.asarray(face_mask, bool),
                                            analysis_size=size, source=str(video_path), clip_starts=(0, 1))
    points = to_analysis_pixels(video_points, full, size)
    x0, y0, x1, y1 = (int(v) for v in box)
    crops = np.empty((len(frames), y1 - y0, x1 - x0, 3), np.float32)
    out = np.full((len(frames), 48, 2), np.nan)
    for index, (frame, homography) in enumerate(zip(frames, motion.homographies[1:])):
        still = stabilize.stabilize_frame(frame, homography)
        crops[index] = to_float_image(np.ascontiguousarray(face_regions.crop_box(still, box)))
        if np.isfinite(points[index]).all():
            out[index] = _apply_inverse(homography, points[index]) - [x0, y0]
    return crops, out


def detected_crop_points(frames, box):
    """The detector's 48 points on frames of the corpus's stabilized frame, in mouth-crop pixels.

    Parameters
    ----------
    frames : iterable of (H, W, 3) uint8
        BGR frames at the analysis size (stabilized corpus frames, or ``face.mp4``'s pictures).
    box : (4,) int
        The mouth box ``x0, y0, x1, y1``.

    Returns
    -------
    (T, 48, 2) float64
        NaN on frames where no face was found.
    """
    return frame_landmarks(frames) - np.asarray(box[:2], np.float64)


def detected_closure_thresholds(stabilized_path, labels_path, box):
    """The closed-lip threshold of the detector's inner-lip gap, learnt from the corpus's own stabilized frames.

    The detector reads the core frames of the corpus's /p b m/ and open vowels
    (:func:`talkmesh.report.mouth_metrics.closure_and_open_frames` of its alignment); the threshold is their
    :func:`talkmesh.report.mouth_metrics.closure_threshold`. It judges both sides of a test sentence, the real
    video and the synthesized mouth, since the detector measures both.

    Parameters
    ----------
    stabilized_path : str or Path
        ``results/corpus/stabilized.mkv``.
    labels_path : str or Path
        The corpus's frame phones.
    box : (4,) int
        The mouth box.

    Returns
    -------
    dict
        ``closure_threshold_px`` (which judges the true side too, as
        :func:`talkmesh.report.mouth_metrics.sequence_metrics` does without ``true_closure_threshold_px``),
        ``closed_gap_px``, ``open_gap_px``, ``closed_frames`` and ``open_frames`` (with a face found).

    Raises
    ------
    InputError
        If the detector finds no face on the corpus's /p b m/ or open-vowel frames, or they are not more open on
        the vowels.
    """
    from talkmesh.io.textgrid import read_frame_labels
    from talkmesh.io.video import VideoReader, read_frames

    closed, opened = closure_and_open_frames(read_frame_labels(labels_path))
    count = min(len(closed), VideoReader(stabilized_path).frame_count)
    picked = np.flatnonzero((closed | opened)[:count])
    gap = inner_gap_px(detected_crop_points(read_frames(stabilized_path, picked), box))
    found = np.isfinite(gap)
    closed, opened = closed[picked] & found, opened[picked] & found
    learnt = closure_threshold(gap[closed], gap[opened], f"{stabilized_path} (the landmark detector on it)")
    return {"closure_threshold_px": learnt["threshold_px"], "closed_gap_px": learnt["closed_gap_px"],
            "open_gap_px": learnt["open_gap_px"],
            "closed_frames": int(closed.sum()), "open_frames": int(opened.sum())}


def nearest_frames(count, fps, times_s):
    """(S,) int: for each time, the frame of a ``count``-frame sequence at ``fps`` nearest to it."""
    return np.clip(np.rint(np.asarray(times_s) * fps).astype(int), 0, count - 1)


def mouth_against_video(model, crops, points, speech_fps, real_crops, real_points, video_fps, reference_points,
                        phones, closure_thresholds):
    """The synthesized mouth of a test sentence against its real video, at the video's frames.

    Parameters
    ----------
    model : MorphableModel
    crops : (T, h, w, 3) uint8
        The synthesized mouth at ``speech_fps``; ``points`` (T, 48, 2) the detector's points on it (pasted onto
        the corpus head), in crop pixels, NaN where no face was found.
    real_crops : (S, h, w, 3) float32
        The real video's mouth crops (:func:`real_video_in_crop`); ``real_points`` (S, 48, 2) the detector's
        points in crop pixels.
    video_fps : float
    reference_points : (48, 2) float
        The corpus reference frame's points in crop pixels (its mouth width is the unit of lip distances).
    phones : (S,) str
        The phone at each video frame.
    closure_thresholds : dict
        :func:`detected_closure_thresholds` of the corpus.

    Returns
    -------
    dict
        :func:`talkmesh.report.mouth_metrics.sequence_metrics` figures over the frames where the detector found
        a face on both sides.
    """
    from talkmesh.report.mouth_metrics import sequence_metrics

    picked = nearest_frames(len(crops), speech_fps, frame_times_s(len(real_crops), video_fps))
    points = np.asarray(points)[picked]
    found = np.isfinite(real_points).all(axis=(1, 2)) & np.isfinite(points).all(axis=(1, 2))
    return sequence_metrics(model, crops[picked][found], None, real_crops[found], real_points[found],
                            reference_points, np.asarray(phones)[found], closure_thresholds, points=points[found])
