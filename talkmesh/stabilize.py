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
from pathlib import Path

import cv2
import numba
import numpy as np

from talkmesh.errors import InputError
from talkmesh.progress import Progress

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


def fit_homography(src, dst, weights=None, robust=None, max_iterations=20):
    """Least-squares planar perspective warp mapping src points onto dst points.

    A weighted, Hartley-normalized DLT gives the start; Levenberg-Marquardt then minimizes the weighted
    reprojection error in ``dst``. With ``robust``, the weights are iteratively reweighted by the residuals
    (scale from their median absolute deviation).

    Parameters
    ----------
    src, dst : (n, 2) float64
        Corresponding points, reference frame and current frame, in pixels; n >= 4.
    weights : (n,) float64, optional
        Per-correspondence confidence, >= 0.
    robust : {None, "huber", "tukey"}
        M-estimator for iteratively reweighted least squares; None is plain least squares.
    max_iterations : int
        Levenberg-Marquardt iterations per reweighting round.

    Returns
    -------
    (3, 3) float64
        H with H[2, 2] == 1, such that dst ~ H @ [src, 1].
    """
    src = np.asarray(src, dtype=np.float64).reshape(-1, 2)
    dst = np.asarray(dst, dtype=np.float64).reshape(-1, 2)
    if src.shape != dst.shape or len(src) < 4:
        raise ValueError(f"need two matching (n >= 4, 2) point arrays, got {src.shape} and {dst.shape}")
    base_weights = np.ones(len(src)) if weights is None else np.asarray(weights, dtype=np.float64).ravel()
    if base_weights.shape != (len(src),) or (base_weights < 0).any() or base_weights.sum() <= 0:
        raise ValueError("weights must be (n,), non-negative and not all zero")
    if robust not in (None, "huber", "tukey"):
        raise ValueError(f"robust must be None, 'huber' or 'tukey', got {robust!r}")
    src_normalizer, dst_normalizer = _hartley_normalizer(src), _hartley_normalizer(dst)
    src_n, dst_n = _apply(src_normalizer, src), _apply(dst_normalizer, dst)
    dst_scale = dst_normalizer[0, 0]  # normalized units per pixel in dst
    parameters = _weighted_dlt(src_n, dst_n, base_weights)
    weights_now = base_weights
    for _ in range(3 if robust else 1):
        parameters = _levenberg_marquardt(src_n, dst_n, weights_now, parameters, max_iterations)
        if robust is None:
            break
        residual_px = np.linalg.norm(_project(parameters, src_n) - dst_n, axis=1) / dst_scale
        previous, weights_now = weights_now, base_weights * _robust_weights(residual_px, robust, base_weights)
        if np.abs(weights_now - previous).max() < 1e-2 * base_weights.max():
            break
    homography_n = np.append(parameters, 1.0).reshape(3, 3)
    homography = np.linalg.solve(dst_normalizer, homography_n @ src_normalizer)
    return homography / homography[2, 2]


def _hartley_normalizer(points):
    """Similarity taking points to zero mean and mean distance sqrt(2) from the origin."""
    center = points.mean(axis=0)
    spread = np.linalg.norm(points - center, axis=1).mean()
    scale = np.sqrt(2.0) / max(spread, 1e-12)
    return np.array([[scale, 0.0, -scale * center[0]], [0.0, scale, -scale * center[1]], [0.0, 0.0, 1.0]])


def _apply(homography, points):
    mapped = points @ homography[:, :2].T + homography[:, 2]
    return mapped[:, :2] / mapped[:, 2:3]


@numba.njit(cache=True)
def _weighted_dlt(src, dst, weights):
    """The 8 parameters (h33 = 1) of the algebraic least-squares fit.

    The smallest eigenvector of the 9 x 9 normal matrix of the weighted 2n x 9 DLT system, accumulated
    point by point (in Hartley-normalized coordinates, where squaring the condition number is harmless).
    """
    normal = np.zeros((9, 9))
    row = np.empty(9)
    for i in range(len(src)):
        x, y, u, v, w = src[i, 0], src[i, 1], dst[i, 0], dst[i, 1], weights[i]
        for target, shift in ((u, 0), (v, 3)):
            row[:] = 0.0
            row[shift], row[shift + 1], row[shift + 2] = x, y, 1.0
            row[6], row[7], row[8] = -target * x, -target * y, -target
            for r in range(9):
                for c in range(r, 9):
                    normal[r, c] += w * row[r] * row[c]
    for r in range(9):
        for c in range(r):
            normal[r, c] = normal[c, r]
    solution = np.linalg.eigh(normal)[1][:, 0]
    return solution[:8] / solution[8]


def _project(parameters, points):
    a = parameters
    x, y = points[:, 0], points[:, 1]
    w = a[6] * x + a[7] * y + 1.0
    return np.stack([(a[0] * x + a[1] * y + a[2]) / w, (a[3] * x + a[4] * y + a[5]) / w], axis=1)


@numba.njit(cache=True)
def _normal_equations(parameters, src, dst, weights, with_jacobian):
    """Weighted cost ``sum_i w_i |dst_i - H(src_i)|^2`` and, when asked, ``J^T W J`` (8, 8) and ``J^T W r`` (8,)."""
    a = parameters
    normal, gradient = np.zeros((8, 8)), np.zeros(8)
    row_u, row_v = np.zeros(8), np.zeros(8)
    cost = 0.0
    for i in range(len(src)):
        x, y = src[i, 0], src[i, 1]
        inverse_w = 1.0 / (a[6] * x + a[7] * y + 1.0)
        u = (a[0] * x + a[1] * y + a[2]) * inverse_w
        v = (a[3] * x + a[4] * y + a[5]) * inverse_w
        residual_u, residual_v = dst[i, 0] - u, dst[i, 1] - v
        cost += weights[i] * (residual_u * residual_u + residual_v * residual_v)
        if not with_jacobian:
            continue
        row_u[0], row_u[1], row_u[2] = x * inverse_w, y * inverse_w, inverse_w
        row_v[3], row_v[4], row_v[5] = x * inverse_w, y * inverse_w, inverse_w
        row_u[6], row_u[7] = -x * u * inverse_w, -y * u * inverse_w
        row_v[6], row_v[7] = -x * v * inverse_w, -y * v * inverse_w
        for r in range(8):
            gradient[r] += weights[i] * (row_u[r] * residual_u + row_v[r] * residual_v)
            for c in range(r, 8):
                normal[r, c] += weights[i] * (row_u[r] * row_u[c] + row_v[r] * row_v[c])
    for r in range(8):
        for c in range(r):
            normal[r, c] = normal[c, r]
    return cost, normal, gradient


@numba.njit(cache=True)
def _levenberg_marquardt(src, dst, weights, parameters, max_iterations):
    """Minimize sum_i weights_i |dst_i - H(src_i)|^2 over the 8 parameters."""
    damping = 1e-3
    parameters = parameters.copy()
    cost = _normal_equations(parameters, src, dst, weights, False)[0]
    for _ in range(max_iterations):
        _, normal, gradient = _normal_equations(parameters, src, dst, weights, True)
        while True:
            damped = normal.copy()
            for r in range(8):
                damped[r, r] += damping * (normal[r, r] + 1e-12)
            step = np.linalg.solve(damped, gradient)
            candidate_cost = _normal_equations(parameters + step, src, dst, weights, False)[0]
            if candidate_cost <= cost:
                break
            damping *= 10.0
            if damping > 1e8:
                return parameters
        parameters, improvement = parameters + step, cost - candidate_cost
        cost, damping = candidate_cost, max(damping / 10.0, 1e-9)
        # 1e-10 in normalized units is about 1e-8 px: far below what flow correspondences resolve.
        if improvement <= 1e-9 * max(cost, 1e-300) or np.abs(step).max() < 1e-10:
            break
    return parameters


def _robust_weights(residual_px, robust, base_weights):
    """IRLS weights psi(r)/r with a scale from the weighted median absolute residual (MAD)."""
    order = np.argsort(residual_px)
    cumulative = np.cumsum(base_weights[order])
    median = residual_px[order][np.searchsorted(cumulative, 0.5 * cumulative[-1])]
    # The floor keeps a near-perfect fit from turning every tiny residual into an outlier.
    scale = max(1.4826 * median, 0.01)
    if robust == "huber":
        threshold = 1.345 * scale
        return np.minimum(1.0, threshold / np.maximum(residual_px, 1e-12))
    threshold = 4.685 * scale
    return np.where(residual_px < threshold, (1.0 - (residual_px / threshold) ** 2) ** 2, 0.0)


# ---------------------------------------------------------------------------------------------------------
# Homographies between sizes, and metrics


def scale_homographies(homographies, from_size, to_size):
    """Move homographies from one image size to another: ``H_to = S H_from S^-1``.

    ``S`` maps pixel centres of the ``from_size`` image onto those of the ``to_size`` image the way
    ``cv2.resize`` does (``x_to = (x_from + 0.5) * sx - 0.5``), which adds a small translation to the
    plain ``diag(sx, sy, 1)``.

    Parameters
    ----------
    homographies : (..., 3, 3) float
    from_size, to_size : (width, height)

    Returns
    -------
    (..., 3, 3) float64
        Normalized so that ``H[..., 2, 2] == 1``.
    """
    scale_x, scale_y = to_size[0] / from_size[0], to_size[1] / from_size[1]
    scaling = np.array([[scale_x, 0.0, 0.5 * scale_x - 0.5], [0.0, scale_y, 0.5 * scale_y - 0.5], [0, 0, 1]])
    scaled = scaling @ np.asarray(homographies, dtype=np.float64) @ np.linalg.inv(scaling)
    return scaled / scaled[..., 2:3, 2:3]


def corner_error_px(estimated, true, size, box=None):
    """Mean distance of the four image corners mapped through estimated and true motion.

    Both sequences are compared as motion relative to their frame 0 (``H[t] @ inv(H[0])``), since the
    estimate is anchored to the first frame and the truth need not be.

    Parameters
    ----------
    estimated, true : (T, 3, 3) float
        Homographies, reference coordinates to frame coordinates.
    size : (width, height)
        Image size, for the corners ``(0, 0), (w - 1, 0), (w - 1, h - 1), (0, h - 1)``.
    box : (4,) float, optional
        ``[x0, y0, x1, y1]``: measure at this box's corners instead (such as the head mask's bounding box,
        where the fit holds, rather than the image corners, where it is extrapolated).

    Returns
    -------
    (T,) float64
        Mean corner distance per frame, pixels.
    """
    estimated, true = np.asarray(estimated, dtype=np.float64), np.asarray(true, dtype=np.float64)
    if estimated.shape != true.shape or estimated.ndim != 3:
        raise ValueError(f"need two (T, 3, 3) arrays of one shape, got {estimated.shape} and {true.shape}")
    x0, y0, x1, y1 = (0, 0, size[0] - 1, size[1] - 1) if box is None else box
    corners = np.array([[x0, y0, 1], [x1, y0, 1], [x1, y1, 1], [x0, y1, 1]], float)

    def mapped_corners(homographies):
        relative = homographies @ np.linalg.inv(homographies[0])
        points = np.einsum("tij,kj->tki", relative, corners)
        return points[..., :2] / points[..., 2:3]

    return np.linalg.norm(mapped_corners(estimated) - mapped_corners(true), axis=2).mean(axis=1)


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


def detect_face(frame):
    """Largest frontal face of an image, from OpenCV's bundled Haar cascades.

    Parameters
    ----------
    frame : (H, W) or (H, W, 3) uint8

    Returns
    -------
    (4,) int64 or None
        Face box ``[x0, y0, x1, y1]``, or None when no face is found.
    """
    gray = cv2.equalizeHist(_gray(frame))
    min_side = max(24, min(gray.shape) // 6)
    for name in ("haarcascade_frontalface_default.xml", "haarcascade_frontalface_alt2.xml"):
        faces = _cascade(name).detectMultiScale(gray, scaleFactor=1.1, minNeighbors=5,
                                                minSize=(min_side, min_side))
        if len(faces):
            x, y, w, h = max(faces, key=lambda box: box[2] * box[3])
            return np.array([x, y, x + w, y + h], dtype=np.int64)
    return None


def detect_eyes(frame, face_box):
    """Eye boxes inside the upper half of a face box (Haar cascade), up to two.

    Parameters
    ----------
    frame : (H, W) or (H, W, 3) uint8
    face_box : (4,) int

    Returns
    -------
    (k, 4) int64
        Eye boxes ``[x0, y0, x1, y1]`` in image pixels, k in 0..2, left to right.
    """
    x0, y0, x1, y1 = (int(value) for value in face_box)
    upper = cv2.equalizeHist(_gray(frame)[y0:y0 + (y1 - y0) // 2 + 1, x0:x1])
    side = max(8, (x1 - x0) // 10)
    eyes = _cascade("haarcascade_eye.xml").detectMultiScale(upper, 1.1, 3, minSize=(side, side))
    boxes = sorted((np.array([x0 + x, y0 + y, x0 + x + w, y0 + y + h]) for x, y, w, h in eyes),
                   key=lambda box: -(box[2] - box[0]) * (box[3] - box[1]))[:2]
    return np.array(sorted(boxes, key=lambda box: box[0]), dtype=np.int64).reshape(-1, 4)


def eye_boxes_from_face(face_box):
    """Where the eyes (with brows) lie in a frontal Haar face box, from average face proportions.

    Parameters
    ----------
    face_box : (4,) int

    Returns
    -------
    (2, 4) int64
        Left and right eye-and-brow boxes, image pixels.
    """
    x0, y0, x1, y1 = face_box
    width, height = x1 - x0, y1 - y0
    return np.array([[x0 + 0.14 * width, y0 + 0.20 * height, x0 + 0.46 * width, y0 + 0.52 * height],
                     [x0 + 0.54 * width, y0 + 0.20 * height, x0 + 0.86 * width, y0 + 0.52 * height]],
                    ).round().astype(np.int64)


def mouth_box(face_box, image_size=None):
    """The lower face (mouth, lips and jaw) of a frontal face box, from face proportions.

    Parameters
    ----------
    face_box : (4,) int
        ``[x0, y0, x1, y1]`` of a frontal face (Haar box: brows to chin).
    image_size : (width, height), optional
        Clip the box to the image.

    Returns
    -------
    (4,) int64
        ``[x0, y0, x1, y1]``: the middle 70 % of the face width, from 70 % of its height (below the nose)
        to 10 % below the box (the chin drops when the jaw opens).
    """
    x0, y0, x1, y1 = face_box
    width, height = x1 - x0, y1 - y0
    box = np.array([x0 + 0.15 * width, y0 + 0.70 * height, x0 + 0.85 * width, y0 + 1.10 * height])
    box = box.round().astype(np.int64)
    if image_size is not None:
        box = np.clip(box, 0, [image_size[0], image_size[1], image_size[0], image_size[1]])
    return box


def crop_box(image, box):
    """The part of an image inside a box.

    Parameters
    ----------
    image : (H, W) or (H, W, c) array
    box : (4,) int
        ``[x0, y0, x1, y1]``, clipped to the image.

    Returns
    -------
    (y1 - y0, x1 - x0, ...) array
        A view into ``image``.
    """
    height, width = image.shape[:2]
    x0, y0, x1, y1 = np.clip(np.asarray(box, dtype=np.int64), 0, [width, height, width, height])
    return image[y0:y1, x0:x1]


def head_mask(reference_frame_bgr, override=None, override_size=None, source=None):
    """Rigid head region of the reference frame: forehead, cheeks and nose, without eyes, mouth, background.

    The face box comes from a Haar cascade (it spans forehead to chin). The mask is its middle half in width
    and its top 66 % in height, without the eye-and-brow boxes (blinks, brow raises): forehead, nose and
    the inner cheeks remain. Below 66 % the upper lip and cheeks move with speech; the outer cheeks are
    the least planar part of the face (they shift against the nose when the head turns) and border on
    hair and background. On the GRID clips a homography fitted to tracked points in this mask leaves
    0.20 px mean residual, against 0.38 px for a mask 76 % wide reaching 70 % down. Detected eyes extend the
    proportional eye boxes when they fall elsewhere.

    Parameters
    ----------
    reference_frame_bgr : (H, W, 3) or (H, W) uint8
        The first frame, at the size the mask is wanted at (usually the analysis size).
    override : list of 4 numbers, or dict, optional
        From config ``stabilize.mask``: a face box ``[x0, y0, x1, y1]`` (eyes and mouth then follow from its
        proportions), or ``{"face": box, "exclude": [box, ...]}`` to give the excluded regions too.
    override_size : (width, height), optional
        Size of the image the override boxes are in (for example the video's size); default the frame's.
    source : str or Path, optional
        The video the frame came from, for the error message.

    Returns
    -------
    (H, W) bool

    Raises
    ------
    InputError
        When no face is found and no override is given, or the override is malformed.
    """
    frame = np.asarray(reference_frame_bgr)
    height, width = frame.shape[:2]
    where = str(source) if source is not None else "the reference frame"
    exclude = None
    if override is not None:
        face_box, exclude = _parse_override(override, where)
        if override_size is not None:
            scale = np.array([width / override_size[0], height / override_size[1]] * 2)
            face_box = (face_box * scale).round().astype(np.int64)
            exclude = None if exclude is None else (exclude * scale).round().astype(np.int64)
    else:
        face_box = detect_face(frame)
        if face_box is None:
            raise InputError(where, "no face found in the first frame",
                             "check that the video shows a frontal face, or set stabilize.mask in config.yaml to "
                             "a face box [x0, y0, x1, y1] in video pixels (or {face: box, exclude: [boxes]})")
    x0, y0, x1, y1 = face_box
    face_width, face_height = x1 - x0, y1 - y0
    mask = np.zeros((height, width), dtype=bool)
    mask[max(y0, 0):max(int(round(y0 + 0.66 * face_height)), 0),
         max(int(round(x0 + 0.25 * face_width)), 0):max(int(round(x1 - 0.25 * face_width)), 0)] = True
    if exclude is None:
        exclude = list(eye_boxes_from_face(face_box))
        if override is None:
            exclude += [_pad_box(box, 0.15) for box in detect_eyes(frame, face_box)]
        exclude.append(mouth_box(face_box))
    for box in exclude:
        bx0, by0, bx1, by1 = np.clip(box, 0, [width, height, width, height])
        mask[by0:by1, bx0:bx1] = False
    if mask.sum() < 200:
        raise InputError(where, f"the head mask has only {int(mask.sum())} pixels",
                         "set stabilize.mask in config.yaml to a larger face box [x0, y0, x1, y1]")
    return mask


def _parse_override(override, where):
    try:
        if isinstance(override, dict):
            face_box = np.asarray(override["face"], dtype=np.float64).reshape(4)
            exclude = np.asarray(override.get("exclude", []), dtype=np.float64).reshape(-1, 4)
        else:
            face_box, exclude = np.asarray(override, dtype=np.float64).reshape(4), None
    except (KeyError, TypeError, ValueError) as error:
        raise InputError(f"{where} (stabilize.mask)", f"cannot read the mask override {override!r} ({error})",
                         "give a box [x0, y0, x1, y1] or {face: [x0, y0, x1, y1], exclude: [[x0, y0, x1, y1], ...]}"
                         ) from error
    if face_box[2] <= face_box[0] or face_box[3] <= face_box[1]:
        raise InputError(f"{where} (stabilize.mask)", f"face box {face_box.tolist()} is empty",
                         "give [x0, y0, x1, y1] with x1 > x0 and y1 > y0")
    return face_box.round().astype(np.int64), None if exclude is None else exclude.round().astype(np.int64)


def _pad_box(box, fraction):
    x0, y0, x1, y1 = box
    pad_x, pad_y = fraction * (x1 - x0), fraction * (y1 - y0)
    return np.array([x0 - pad_x, y0 - pad_y, x1 + pad_x, y1 + pad_y]).round().astype(np.int64)


_cascades = {}


def _cascade(name):
    if name not in _cascades:
        path = Path(cv2.data.haarcascades) / name
        classifier = cv2.CascadeClassifier(str(path))
        if classifier.empty():
            raise RuntimeError(f"OpenCV's Haar cascade {path} is missing or unreadable; reinstall opencv")
        _cascades[name] = classifier
    return _cascades[name]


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


def _gray(image):
    image = np.asarray(image)
    return cv2.cvtColor(image, cv2.COLOR_BGR2GRAY) if image.ndim == 3 else image


def _resize(image, size):
    image = np.asarray(image)
    if (image.shape[1], image.shape[0]) == tuple(size):
        return image
    return cv2.resize(image, tuple(size), interpolation=cv2.INTER_AREA)
