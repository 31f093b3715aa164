"""Perspective normalization: remove head motion with one planar homography per frame.

Conventions (``reference/algorithms.md`` sections 1-2):

- A homography ``H`` maps reference (first-frame) coordinates to frame-t coordinates, ``p_t ~ H p_ref``,
  with ``H[2, 2] == 1``. The stabilized frame is ``out(p) = frame(H p)``
  (``cv2.warpPerspective(frame, H, size, flags=INTER_LINEAR | WARP_INVERSE_MAP)``).
- Motion is estimated at an analysis size (320x240 by default) and moved to other sizes with
  `scale_homographies`.
- Boxes are ``[x0, y0, x1, y1]`` in pixels, x1 and y1 exclusive.

The estimate per frame: dense DIS flow from the reference to the frame pre-warped by the current estimate,
inside a head mask (forehead, cheeks and nose; no eyes, mouth, jaw or background), sampled on a grid and
weighted by local texture, a robust (Huber IRLS) least-squares homography fitted to it and composed onto the
estimate, repeated until the update moves no corner of the mask's bounding box by more than 0.2 px (at
most three rounds: on GRID the second round's update is already at the flow's noise level, and more rounds
changed nothing measurable; the third serves fast head motion). A 0.05 px tolerance spent 2.5 rounds a frame
instead of 1.5 for the same corner error on the demo corpus (0.246 px at the mask box) and 0.001 px less
jitter on GRID. Each frame starts from the previous frame's estimate, always measured against the first
frame, so errors do not accumulate.

A corpus of many takes (``clip_starts``) registers the first frame of each take to the reference afresh,
never from the last frame of the take before (the head sits up to 20 px elsewhere in another GRID take): by
the similarity taking the reference's face box (Haar cascade) onto the take's. Fitted across takes, a full
homography to DIS flow took shapes no head makes (another take's light and expression, and a smile in the
reference, bend it), and refining the similarity lowered the zero-mean correlation with the reference on 28
GRID takes: upper face 0.849 with the boxes, 0.734 refined by DIS flow (0.587 unregistered); head mask 0.859
with the boxes, 0.83 refined by ECC on the upper face (which raises the upper face it maximizes). Without face boxes (a face the cascade misses), the similarity is fitted to DIS flow
in the mask (`fit_similarity`). That frame, brought into the reference's coordinates, is the take's own reference:
the take's frames are fitted against it (same light, same expression), each ``H = H_within @ S``, always
measured against it, so errors do not accumulate within a take nor carry over to the next.

Every estimate is checked as it is made (`plausible_homography`): a scale or shear no head makes, a
perspective that folds the face plane, or a face plane thrown out of the picture stops that frame's rounds
at once, so no implausible homography is ever warped with or chained on; so does a residual that grows far
beyond the take's recent ones. Such a frame is registered again from its take's start, and if that fails
too it keeps the previous frame's motion and is counted as diverged (``HeadMotion.diverged``). A frame that
cannot anchor its take (no face where the reference has one, no texture in the head mask: a video decoded from
mid-stream starts grey, then shows blocks) is counted as diverged too, and the take is anchored at its next frame;
so is a take whose frames diverged on 3 of the last 5 since its anchor (GRID's lrarzn, used as a test sentence:
a face found among the blocks of its fifth frame, 70 of its 75 frames diverged against it; anchored again at
its 13th, 9 diverged, all before it).
"""
from collections import namedtuple

import cv2
import numpy as np

from talkmesh.core.errors import InputError
from talkmesh.core.progress import Progress, log
from talkmesh.corpus.face_regions import _gray, _resize, detect_face, head_mask
from talkmesh.corpus.homography import _apply, fit_homography, fit_similarity, scale_homographies

ANALYSIS_SIZE = (320, 240)
_DIS_PRESETS = {"dis_fast": cv2.DISOPTICAL_FLOW_PRESET_FAST, "dis_medium": cv2.DISOPTICAL_FLOW_PRESET_MEDIUM}

HeadMotion = namedtuple("HeadMotion", ["homographies", "residuals", "iterations", "diverged"],
                        defaults=(None,))
HeadMotion.__doc__ = """Result of `estimate_head_motion`.

homographies : (T, 3, 3) float64
    ``p_t ~ H[t] p_ref`` at the analysis size; ``H[0]`` is the identity.
residuals : (T,) float64
    Mean absolute grey-level difference (0..255) between the reference (with many takes: the take's first frame
    brought into the reference's coordinates; 0 there) and the stabilized frame in the mask.
iterations : (T,) int64
    Flow-and-fit rounds spent on each frame.
diverged : (T,) bool
    Frames whose fit diverged even when registered afresh: they keep the previous frame's motion.
"""

MAX_SCALE_CHANGE = 1.5
"""A head's image is at most this much larger or smaller than in the reference (GRID's varies by 1-2 %)."""

MAX_ANISOTROPY = 1.25
"""Largest ratio of the homography's two affine stretches: a frontal head turned 37 degrees is foreshortened
by cos 37 = 0.8 across; more is a shear no head makes."""

MAX_PERSPECTIVE = 0.15
"""Largest change of the projective divisor ``w`` over the head mask's box (a plane tilted past ~40 degrees
at a normal focal length); it reaches 0 where the plane folds over."""

FRESH_ROUNDS = 4
"""A take's first frame, or a frame registered again afresh, gets this many times ``max_iterations`` rounds."""

RESIDUAL_GROWTH = 3.0
RESIDUAL_MARGIN_GREY = 4.0
"""A frame whose residual exceeds ``RESIDUAL_GROWTH`` times the median of its take's last frames, plus
``RESIDUAL_MARGIN_GREY`` grey levels, is registered again afresh (the demo corpus's frames stay within 1.6x)."""

REANCHOR_AFTER = (3, 5)
"""A take (but the first, whose anchor is the reference itself) whose fit diverged on 3 of its last 5 frames since
its anchor is anchored again, at its next frame that can anchor it (its anchor was wrong: a video decoded from
mid-stream shows a face among blocks in its first frames)."""


def plausible_homography(homography, box_corners, size):
    """Whether a head motion estimate is one a head can make.

    Parameters
    ----------
    homography : (3, 3) float
        ``p_t ~ H p_ref``, normalized so ``H[2, 2] == 1``.
    box_corners : (4, 2) float
        Corners of the head mask's box in the reference, pixels.
    size : (width, height)
        The frame, pixels.

    Returns
    -------
    bool
        False for a non-finite matrix, a scale outside ``1 / MAX_SCALE_CHANGE .. MAX_SCALE_CHANGE``, affine
        stretches more unequal than `MAX_ANISOTROPY`, a projective divisor that varies by more than
        `MAX_PERSPECTIVE` over the box, or a box mapped more than a frame's size out of the picture.
    """
    homography = np.asarray(homography, dtype=np.float64)
    if not np.isfinite(homography).all() or abs(homography[2, 2]) < 1e-12:
        return False
    homography = homography / homography[2, 2]
    divisor = box_corners @ homography[2, :2] + 1.0
    if divisor.min() <= 0 or divisor.max() - divisor.min() > MAX_PERSPECTIVE:
        return False
    scale, anisotropy = homography_scale_shear(homography[None], box_corners.mean(axis=0))
    if not 1.0 / MAX_SCALE_CHANGE <= scale[0] <= MAX_SCALE_CHANGE or anisotropy[0] > MAX_ANISOTROPY:
        return False
    mapped = _apply(homography, box_corners)
    width, height = size
    return bool((mapped > -np.array([width, height])).all() and (mapped < 2 * np.array([width, height])).all())


def homography_scale_shear(homographies, point=(0.0, 0.0)):
    """Scale and anisotropy of each homography's local affine part (its Jacobian) at a reference point.

    Parameters
    ----------
    homographies : (T, 3, 3) float
    point : (2,) float
        Where in the reference, pixels (for example the head mask's centre).

    Returns
    -------
    scale : (T,) float64
        Geometric mean of the two stretches (1: the head's size in the reference).
    anisotropy : (T,) float64
        Ratio of the larger stretch to the smaller, >= 1 (1: no shear or foreshortening).
    """
    homographies = np.asarray(homographies, dtype=np.float64)
    homographies = homographies / homographies[:, 2:3, 2:3]
    point = np.append(np.asarray(point, dtype=np.float64), 1.0)
    mapped = homographies @ point  # (T, 3): the point's image, before the division by w
    # d(u / w) / dp = (A - (u / w) h3^T) / w, with A the top-left 2 x 2 and h3 the projective row
    jacobian = (homographies[:, :2, :2] - (mapped[:, :2] / mapped[:, 2:3])[:, :, None]
                * homographies[:, 2:3, :2]) / mapped[:, 2, None, None]
    stretches = np.linalg.svd(jacobian, compute_uv=False)
    return np.sqrt(stretches[:, 0] * stretches[:, 1]), stretches[:, 0] / stretches[:, 1]


# ---------------------------------------------------------------------------------------------------------
# Homography fitting


# ---------------------------------------------------------------------------------------------------------
# Homographies between sizes, and metrics


def rigid_point_jitter_px(reference, frames, mask, max_points=200):
    """Mean displacement of rigid face points from their reference positions, tracked with pyramidal LK.

    Corners found by ``cv2.goodFeaturesToTrack`` in the mask of the reference are tracked from the reference
    directly into every frame (not frame to frame, so tracking drift does not add up). On stabilized frames
    a perfect stabilization leaves them where they were.

    Parameters
    ----------
    reference : (H, W) or (H, W, 3) uint8
    frames : iterable of (H, W) or (H, W, 3) uint8
        Frames of the reference's size (stabilized, or raw for the baseline).
    mask : (H, W) bool
        Where to pick the points (rigid parts of the face).
    max_points : int

    Returns
    -------
    float
        Mean over frames and tracked points of the distance to the reference position, pixels.
    """
    reference = _gray(reference)
    corners = cv2.goodFeaturesToTrack(reference, max_points, 0.01, 5, mask=np.asarray(mask, np.uint8) * 255)
    if corners is None or len(corners) < 4:
        raise ValueError("fewer than 4 trackable corners in the mask")
    corners = corners.astype(np.float32)
    distances = []
    for frame in frames:
        tracked, status, _ = cv2.calcOpticalFlowPyrLK(reference, _gray(frame), corners, None, winSize=(21, 21),
                                                      maxLevel=3)
        found = status.ravel() == 1
        distances.append(np.linalg.norm(tracked[found] - corners[found], axis=-1).mean())
    return float(np.mean(distances))


def frame_to_frame_jitter_px(frames, mask, clip_starts=(0,), max_points=200, max_backward_px=0.1):
    """Mean frame-to-frame motion of rigid face points, tracked with pyramidal LK through each take.

    At each take's first frame, corners (``cv2.goodFeaturesToTrack``) are picked in the mask and then carried
    from frame to frame; each step is tracked forward and back, and a point whose backward track misses its
    start by more than ``max_backward_px`` is left out of that step (and dropped). On stabilized frames a
    perfect stabilization leaves the points still, up to the instrument's own noise (`lk_noise_px`); on the raw
    frames the figure is the head's own motion. No step spans two takes.

    Parameters
    ----------
    frames : iterable of (H, W) or (H, W, 3) uint8
    mask : (H, W) bool
        The rigid parts of the face (the head mask: forehead, nose, cheeks).
    clip_starts : sequence of int
        First frame of each take.
    max_points : int
    max_backward_px : float

    Returns
    -------
    (S,) float64
        Mean displacement of the points at each step within a take (S = frames minus takes), pixels.
    """
    starts = {int(start) for start in clip_starts} | {0}
    mask_u8 = np.asarray(mask, np.uint8) * 255
    steps, previous, points = [], None, None
    for index, frame in enumerate(frames):
        gray = _gray(frame)
        if index in starts or points is None or len(points) < 4:
            points = cv2.goodFeaturesToTrack(gray, max_points, 0.01, 5, mask=mask_u8)
            if points is None or len(points) < 4:
                raise ValueError(f"fewer than 4 trackable corners in the mask at frame {index}")
            points = points.astype(np.float32).reshape(-1, 1, 2)
            previous = gray
            continue
        forward, status, _ = cv2.calcOpticalFlowPyrLK(previous, gray, points, None, winSize=(21, 21), maxLevel=3)
        backward, back_status, _ = cv2.calcOpticalFlowPyrLK(gray, previous, forward, None, winSize=(21, 21),
                                                            maxLevel=3)
        good = ((status.ravel() == 1) & (back_status.ravel() == 1)
                & (np.linalg.norm((backward - points).reshape(-1, 2), axis=1) < max_backward_px))
        if good.any():
            steps.append(float(np.linalg.norm((forward - points).reshape(-1, 2)[good], axis=1).mean()))
        points, previous = forward[good], gray
    return np.array(steps, dtype=np.float64)


def lk_noise_px(frame, mask, noise_grey, shifts=((0.25, -0.15), (-0.4, 0.3), (0.1, 0.45)), seed=0,
                max_points=200):
    """The jitter instrument's own error: LK on a frame against itself moved by a known sub-pixel shift.

    The shifted copy (bicubic) and the original both get independent Gaussian noise of ``noise_grey`` grey
    levels (a camera's and a codec's noise); the corners of `frame_to_frame_jitter_px` are tracked from one to
    the other and compared with the known shift.

    Parameters
    ----------
    frame : (H, W) or (H, W, 3) uint8
    mask : (H, W) bool
    noise_grey : float
        Standard deviation of the added noise, grey levels (0..255).
    shifts : sequence of (dx, dy)
        Known shifts, pixels.

    Returns
    -------
    float
        Mean distance between the tracked and the known displacement, pixels.
    """
    rng = np.random.default_rng(seed)
    gray = _gray(frame).astype(np.float32)
    points = cv2.goodFeaturesToTrack(_gray(frame), max_points, 0.01, 5, mask=np.asarray(mask, np.uint8) * 255)
    points = points.astype(np.float32).reshape(-1, 1, 2)
    errors = []
    for dx, dy in shifts:
        moved = cv2.warpAffine(gray, np.array([[1.0, 0.0, dx], [0.0, 1.0, dy]]), gray.shape[::-1],
                               flags=cv2.INTER_CUBIC, borderMode=cv2.BORDER_REPLICATE)
        first, second = (np.clip(image + rng.normal(0, noise_grey, image.shape), 0, 255).astype(np.uint8)
                         for image in (gray, moved))
        tracked, status, _ = cv2.calcOpticalFlowPyrLK(first, second, points, None, winSize=(21, 21), maxLevel=3)
        found = status.ravel() == 1
        errors.append(np.linalg.norm((tracked - points).reshape(-1, 2)[found] - [dx, dy], axis=1).mean())
    return float(np.mean(errors))


# ---------------------------------------------------------------------------------------------------------
# Face geometry: head mask and mouth box


# ---------------------------------------------------------------------------------------------------------
# Motion estimation and stabilization


def estimate_head_motion(frames, mask=None, analysis_size=ANALYSIS_SIZE, method="dis_medium", step_px=2,
                         robust="huber", max_iterations=3, tolerance_px=0.2, frame_count=None, source=None,
                         clip_starts=None):
    """Homography of every frame against the first, from dense flow in the head mask.

    Streams: only the reference and the current frame are held, so ``frames`` may be a generator over a
    long video.

    Parameters
    ----------
    frames : iterable of (h, w, 3) or (h, w) uint8
        The video, BGR or grey, at any size (resized to ``analysis_size``); the first frame is the reference.
    mask : (H, W) bool, optional
        Rigid head region at the analysis size (`head_mask`); found on the first frame when omitted.
    analysis_size : (width, height)
    method : {"dis_medium", "dis_fast"}
        DIS preset for the flow (see ``benchmarks/stabilize_flow.py``).
    step_px : int
        Grid spacing of the correspondences sampled from the flow.
    robust : {None, "huber", "tukey"}
        M-estimator of `fit_homography`.
    max_iterations : int
        Flow-and-fit rounds per frame at most.
    tolerance_px : float
        Stop when an update moves no corner of the mask's bounding box by more than this.
    frame_count : int, optional
        Number of frames, for progress reports.
    source : str, optional
        The video's name, for progress reports and error messages.
    clip_starts : sequence of int, optional
        First frame of each take of a corpus of many: each is registered to the reference afresh (at its first
        frame that can anchor it).

    Returns
    -------
    HeadMotion
        ``homographies (T, 3, 3)``, ``residuals (T,)``, ``iterations (T,)``, ``diverged (T,)``.
    """
    frames = iter(frames)
    try:
        first = next(frames)
    except StopIteration:
        raise InputError(source or "the video", "has no frames", "check the video file") from None
    reference_color = _resize(first, analysis_size)
    if mask is None:
        mask = head_mask(reference_color, source=source)
    reference = _gray(reference_color)
    estimator = _MotionEstimator(reference, mask, method, step_px, robust)
    reference_estimator, anchor = estimator, np.eye(3)
    reference_face = detect_face(reference_color) if clip_starts is not None and len(clip_starts) > 1 else None
    starts = {int(start) for start in (() if clip_starts is None else clip_starts)} - {0}
    homographies, residuals, iterations, diverged = [np.eye(3)], [0.0], [0], [False]
    take_residuals = []  # the accepted residuals of the current take, for the growth check
    take_diverged = []  # whether each of the current take's frames since its anchor diverged
    anchoring = False  # a take whose first frames could not anchor it: its next frame is tried
    anchor_frame = 0  # the frame that anchors the current take (0: the reference)
    progress = Progress(f"stabilize {source or ''}".strip(), total=frame_count or 0)
    progress.update()
    for index, frame in enumerate(frames, start=1):
        color = _resize(frame, analysis_size)
        gray = _gray(color)
        if index in starts or anchoring:
            # A new take: its first frame registered to the reference afresh by a similarity, the one taking
            # the reference's face box onto its own (without faces: fitted to DIS flow), then its frames against
            # that frame brought into the reference's coordinates, which shares their light and expression.
            # A frame that cannot anchor the take (no face where the reference has one, an implausible fit, no
            # texture in the head mask: a video decoded from mid-stream starts grey) keeps the previous frame's
            # motion, marked diverged, and the take is anchored at the next frame that can.
            face = None if reference_face is None else detect_face(color)
            if face is not None:
                candidate, rounds = _box_similarity(reference_face, face), 0
                if not plausible_homography(candidate, reference_estimator.box_corners, reference_estimator.size):
                    candidate = None
            elif reference_face is None:
                candidate, rounds = reference_estimator.register_take(gray, np.eye(3))
            else:
                candidate, rounds = None, 0
            take_estimator = None if candidate is None else _MotionEstimator(
                _gray(stabilize_frame(gray, candidate, interpolation=cv2.INTER_CUBIC)), mask, method, step_px, robust)
            anchoring = take_estimator is None or not take_estimator.textured
            if not anchoring:
                anchor, estimator, take_residuals, take_diverged = candidate, take_estimator, [], []
                anchor_frame = index
            homographies.append(homographies[-1] if anchoring else anchor)
            residuals.append(0.0)
            iterations.append(rounds)
            diverged.append(anchoring)
            progress.update()
            continue
        homography, residual, rounds = estimator.estimate(gray, homographies[-1], max_iterations, tolerance_px)
        recent = take_residuals[-50:]
        limit = RESIDUAL_GROWTH * float(np.median(recent)) + RESIDUAL_MARGIN_GREY if recent else np.inf
        if not np.isfinite(residual) or residual > limit:
            # diverged, or drifted off: registered afresh from the take's anchor instead of chained on
            retry, retry_residual, retry_rounds = estimator.estimate(gray, anchor, FRESH_ROUNDS * max_iterations,
                                                                     tolerance_px)
            rounds += retry_rounds
            if retry_residual < residual:
                homography, residual = retry, retry_residual
        failed = not np.isfinite(residual) or residual > limit
        if failed:  # the previous frame's motion is kept, and the next frame starts from it
            homography = homographies[-1]
            residual = estimator.residual(gray, homography)
        else:
            take_residuals.append(residual)
        take_diverged.append(failed)
        # the first take's anchor is the reference itself: only a later take's can be wrong
        anchoring = anchor_frame > 0 and sum(take_diverged[-REANCHOR_AFTER[1]:]) >= REANCHOR_AFTER[0]
        homographies.append(homography)
        residuals.append(residual)
        iterations.append(rounds)
        diverged.append(failed)
        progress.update()
    progress.close()
    diverged = np.array(diverged, dtype=bool)
    if diverged.any():
        log.warning(f"stabilize {source or ''}: the fit diverged on {int(diverged.sum())} of {len(diverged)} "
                    f"frames (first: frame {int(np.argmax(diverged))}), even registered afresh; they keep the "
                    "previous frame's motion. Check those frames for a face turned away, covered or out of view")
    return HeadMotion(np.array(homographies), np.array(residuals), np.array(iterations, dtype=np.int64), diverged)


class _MotionEstimator:
    """What stays fixed over a video: the reference, its mask, the sample grid and the flow object."""

    def __init__(self, reference, mask, method, step_px, robust):
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != reference.shape:
            raise ValueError(f"mask {mask.shape} does not match the analysis size {reference.shape}")
        if method not in _DIS_PRESETS:
            raise ValueError(f"method must be one of {sorted(_DIS_PRESETS)}, got {method!r}")
        self.reference, self.mask, self.robust = reference, mask, robust
        rows, cols = np.nonzero(mask)
        # Flow is computed on the mask's bounding box plus a margin, not the whole frame: cheaper, and the
        # background cannot pull the flow at the mask's edge.
        margin = 16
        self.window = (max(rows.min() - margin, 0), min(rows.max() + margin + 1, reference.shape[0]),
                       max(cols.min() - margin, 0), min(cols.max() + margin + 1, reference.shape[1]))
        grid = np.zeros_like(mask)
        grid[::step_px, ::step_px] = True
        sample_rows, sample_cols = np.nonzero(mask & grid)
        self.points = np.stack([sample_cols, sample_rows], axis=1).astype(np.float64)
        self.window_index = (sample_rows - self.window[0], sample_cols - self.window[2])
        # DIS matches patches: where the reference is flat its flow is interpolated, so texture sets the weight.
        self.weights = self._texture_weights(reference)[sample_rows, sample_cols]
        self.flow = cv2.DISOpticalFlow_create(_DIS_PRESETS[method])
        self.reference_window = self._crop(reference)
        self.mask_window = self._crop(mask)
        # Convergence is judged where the fit has data: at the mask's bounding-box corners, not extrapolated.
        self.box_corners = np.array([[cols.min(), rows.min()], [cols.max(), rows.min()],
                                     [cols.max(), rows.max()], [cols.min(), rows.max()]], dtype=np.float64)
        self.size = (reference.shape[1], reference.shape[0])
        self.textured = bool(self.weights.sum() > 0)  # False: a flat reference (a grey frame), nothing to match

    @staticmethod
    def _texture_weights(image):
        """Smaller eigenvalue of the local structure tensor, normalized to median 1, capped at 4."""
        image = image.astype(np.float32)
        gx = cv2.Sobel(image, cv2.CV_32F, 1, 0, ksize=3) / 8
        gy = cv2.Sobel(image, cv2.CV_32F, 0, 1, ksize=3) / 8
        xx, yy, xy = (cv2.boxFilter(product, -1, (7, 7)) for product in (gx * gx, gy * gy, gx * gy))
        smaller = 0.5 * (xx + yy) - np.sqrt(0.25 * (xx - yy) ** 2 + xy ** 2)
        smaller = np.maximum(smaller, 0)
        return np.minimum(smaller / max(float(np.median(smaller)), 1e-6), 4.0).astype(np.float64)

    def _crop(self, image):
        top, bottom, left, right = self.window
        return np.ascontiguousarray(image[top:bottom, left:right])  # DIS needs contiguous images

    def estimate(self, frame, initial, max_iterations, tolerance_px):
        """``(homography, residual, rounds)``; the residual is inf when a round gave an implausible motion,
        which is then returned without being warped with."""
        homography, rounds, plausible = self._refine(frame, initial, lambda moved: fit_homography(
            self.points, moved, self.weights, self.robust), max_iterations, tolerance_px)
        return homography, self.residual(frame, homography) if plausible else float("inf"), rounds

    def register_take(self, frame, initial, max_rounds=3 * FRESH_ROUNDS, tolerance_px=0.1):
        """Similarity ``p_frame ~ S p_ref`` of another take's first frame: DIS flow in the mask, a robust
        (Tukey) similarity fit, repeated; ``(None, rounds)`` when it is not plausible.

        Parameters
        ----------
        frame : (H, W) uint8
        initial : (3, 3) float64
            Where to start (from the face boxes of the two frames, `_box_similarity`).
        """
        similarity, rounds, plausible = self._refine(frame, initial, lambda moved: fit_similarity(
            self.points, moved, self.weights, robust="tukey"), max_rounds, tolerance_px)
        return similarity if plausible else None, rounds

    def _refine(self, frame, initial, fit, max_rounds, tolerance_px):
        """Warp, flow, fit and compose until the fit's update moves the mask's box corners less than
        ``tolerance_px``: ``(transform (3, 3), rounds, plausible)``; it stops at the first non-finite flow or
        implausible motion (``plausible`` False).

        ``fit`` maps the moved points (N, 2) to the update (3, 3) taking the reference points onto them.
        """
        transform = initial.copy()
        rounds = 0
        for rounds in range(1, max_rounds + 1):
            # Cubic: linear interpolation blurs by an amount that depends on the sub-pixel phase, which biases
            # the residual flow.
            warped = self._warp_window(frame, transform, cv2.INTER_CUBIC)
            flow = self.flow.calc(self.reference_window, warped, None)
            moved = self.points + flow[self.window_index]
            if not np.isfinite(moved).all():
                return transform, rounds, False
            update = fit(moved)
            transform = transform @ update
            transform /= transform[2, 2]
            if not plausible_homography(transform, self.box_corners, self.size):
                return transform, rounds, False
            if np.linalg.norm(_apply(update, self.box_corners) - self.box_corners, axis=1).max() < tolerance_px:
                break
        return transform, rounds, True

    def residual(self, frame, homography):
        """Mean absolute grey-level difference from the reference in the mask, the frame warped still."""
        return float(np.abs(self._warp_window(frame, homography, cv2.INTER_LINEAR).astype(np.float32)
                            - self.reference_window.astype(np.float32))[self.mask_window].mean())

    def _warp_window(self, frame, homography, interpolation):
        """The flow window of the stabilized frame, (bottom - top, right - left): `stabilize_frame` cropped."""
        top, bottom, left, right = self.window
        offset = np.array([[1.0, 0.0, left], [0.0, 1.0, top], [0.0, 0.0, 1.0]])
        return cv2.warpPerspective(frame, homography @ offset, (right - left, bottom - top),
                                   flags=interpolation | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_REPLICATE)


def _box_similarity(reference_box, box):
    """The similarity taking one face box onto another (identity when either is missing). (3, 3) float64"""
    if reference_box is None or box is None:
        return np.eye(3)
    reference_box, box = np.asarray(reference_box, np.float64), np.asarray(box, np.float64)
    scale = (box[2] - box[0]) / (reference_box[2] - reference_box[0])
    centre, reference_centre = (box[:2] + box[2:]) / 2, (reference_box[:2] + reference_box[2:]) / 2
    return np.array([[scale, 0.0, centre[0] - scale * reference_centre[0]],
                     [0.0, scale, centre[1] - scale * reference_centre[1]], [0.0, 0.0, 1.0]])


def stabilize_frame(frame, homography, homography_size=None, interpolation=cv2.INTER_LINEAR):
    """Warp a frame still: ``out(p) = frame(H p)``, so the head sits where it was in the reference.

    Parameters
    ----------
    frame : (h, w) or (h, w, c) image
    homography : (3, 3) float
        ``p_t ~ H p_ref`` for this frame.
    homography_size : (width, height), optional
        Size the homography was estimated at (for example the analysis size); it is scaled to the frame's
        size with `scale_homographies`. Default: the frame's own size.
    interpolation : int
        ``cv2.INTER_LINEAR`` or ``cv2.INTER_CUBIC``.

    Returns
    -------
    image like ``frame``
        Pixels that come from outside the frame repeat its border.
    """
    size = (frame.shape[1], frame.shape[0])
    if homography_size is not None and tuple(homography_size) != size:
        homography = scale_homographies(homography, homography_size, size)
    return cv2.warpPerspective(frame, np.asarray(homography, dtype=np.float64), size,
                               flags=interpolation | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_REPLICATE)


