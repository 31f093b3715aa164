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
"""
from collections import namedtuple

import cv2
import numpy as np

from talkmesh.core.errors import InputError
from talkmesh.core.progress import Progress
from talkmesh.corpus.face_regions import _gray, _resize, head_mask
from talkmesh.corpus.homography import _apply, fit_homography, scale_homographies

ANALYSIS_SIZE = (320, 240)
_DIS_PRESETS = {"dis_fast": cv2.DISOPTICAL_FLOW_PRESET_FAST, "dis_medium": cv2.DISOPTICAL_FLOW_PRESET_MEDIUM}

HeadMotion = namedtuple("HeadMotion", ["homographies", "residuals", "iterations"])
HeadMotion.__doc__ = """Result of `estimate_head_motion`.

homographies : (T, 3, 3) float64
    ``p_t ~ H[t] p_ref`` at the analysis size; ``H[0]`` is the identity.
residuals : (T,) float64
    Mean absolute grey-level difference (0..255) between the reference and the stabilized frame in the mask.
iterations : (T,) int64
    Flow-and-fit rounds spent on each frame.
"""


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


# ---------------------------------------------------------------------------------------------------------
# Face geometry: head mask and mouth box


# ---------------------------------------------------------------------------------------------------------
# Motion estimation and stabilization


def estimate_head_motion(frames, mask=None, analysis_size=ANALYSIS_SIZE, method="dis_medium", step_px=2,
                         robust="huber", max_iterations=3, tolerance_px=0.2, frame_count=None, source=None):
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

    Returns
    -------
    HeadMotion
        ``homographies (T, 3, 3)``, ``residuals (T,)``, ``iterations (T,)``.
    """
    frames = iter(frames)
    try:
        first = next(frames)
    except StopIteration:
        raise InputError(source or "the video", "has no frames", "check the video file") from None
    reference_color = _resize(first, analysis_size)
    if mask is None:
        mask = head_mask(reference_color, source=source)
    estimator = _MotionEstimator(_gray(reference_color), mask, method, step_px, robust)
    homographies, residuals, iterations = [np.eye(3)], [0.0], [0]
    progress = Progress(f"stabilize {source or ''}".strip(), total=frame_count or 0)
    progress.update()
    for frame in frames:
        homography, residual, rounds = estimator.estimate(_gray(_resize(frame, analysis_size)),
                                                          homographies[-1], max_iterations, tolerance_px)
        homographies.append(homography)
        residuals.append(residual)
        iterations.append(rounds)
        progress.update()
    progress.close()
    return HeadMotion(np.array(homographies), np.array(residuals), np.array(iterations, dtype=np.int64))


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
        homography = initial.copy()
        rounds = 0
        for rounds in range(1, max_iterations + 1):
            # Cubic: linear interpolation blurs by an amount that depends on the sub-pixel phase, which biases
            # the residual flow.
            warped = self._warp_window(frame, homography, cv2.INTER_CUBIC)
            flow = self.flow.calc(self.reference_window, warped, None)
            moved = self.points + flow[self.window_index]
            update = fit_homography(self.points, moved, self.weights, self.robust)
            homography = homography @ update
            homography /= homography[2, 2]
            if np.linalg.norm(_apply(update, self.box_corners) - self.box_corners, axis=1).max() < tolerance_px:
                break
        residual = np.abs(self._warp_window(frame, homography, cv2.INTER_LINEAR).astype(np.float32)
                          - self.reference_window.astype(np.float32))[self.mask_window].mean()
        return homography, float(residual), rounds

    def _warp_window(self, frame, homography, interpolation):
        """The flow window of the stabilized frame, (bottom - top, right - left): `stabilize_frame` cropped."""
        top, bottom, left, right = self.window
        offset = np.array([[1.0, 0.0, left], [0.0, 1.0, top], [0.0, 0.0, 1.0]])
        return cv2.warpPerspective(frame, homography @ offset, (right - left, bottom - top),
                                   flags=interpolation | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_REPLICATE)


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


