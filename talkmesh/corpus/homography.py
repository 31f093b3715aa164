"""Planar homographies: a robust weighted fit (DLT, then Levenberg-Marquardt), rescaling, corner error.
"""
import numba
import numpy as np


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


def fit_similarity(src, dst, weights=None, robust="tukey", rounds=5):
    """Weighted least-squares similarity (rotation, uniform scale, translation) mapping src onto dst.

    The 4-parameter model of a rigid head seen from the front at another distance: no shear and no
    perspective, so flow errors of changed appearance (another take's light or expression) cannot bend it.

    Parameters
    ----------
    src, dst : (n, 2) float64
        Corresponding points, n >= 2.
    weights : (n,) float64, optional
    robust : {None, "huber", "tukey"}
        M-estimator of the reweighting rounds (scale from the median absolute residual).
    rounds : int
        Reweighting rounds.

    Returns
    -------
    (3, 3) float64
        ``[[a, -b, tx], [b, a, ty], [0, 0, 1]]`` with dst ~ S @ [src, 1].
    """
    src = np.asarray(src, dtype=np.float64).reshape(-1, 2)
    dst = np.asarray(dst, dtype=np.float64).reshape(-1, 2)
    if src.shape != dst.shape or len(src) < 2:
        raise ValueError(f"need two matching (n >= 2, 2) point arrays, got {src.shape} and {dst.shape}")
    base_weights = np.ones(len(src)) if weights is None else np.asarray(weights, dtype=np.float64).ravel()
    x, y = src[:, 0], src[:, 1]
    ones, zeros = np.ones_like(x), np.zeros_like(x)
    design = np.concatenate([np.stack([x, -y, ones, zeros], 1), np.stack([y, x, zeros, ones], 1)])
    target = np.concatenate([dst[:, 0], dst[:, 1]])
    weights_now = base_weights
    for _ in range(rounds if robust else 1):
        root = np.sqrt(np.concatenate([weights_now, weights_now]))
        a, b, tx, ty = np.linalg.lstsq(design * root[:, None], target * root, rcond=None)[0]
        if robust is None:
            break
        residual_px = np.hypot(*(design @ [a, b, tx, ty] - target).reshape(2, -1))
        weights_now = base_weights * _robust_weights(residual_px, robust, base_weights)
    return np.array([[a, -b, tx], [b, a, ty], [0.0, 0.0, 1.0]])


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


def stabilize_points(points, homography):
    """Undo head motion: map points of frame t back into frame 0 with the inverse of its homography.

    Parameters
    ----------
    points : (..., 48, 2) float64
        Image points of frame t (or (T, 48, 2) of T frames with ``homography`` (T, 3, 3)).
    homography : (3, 3) or (T, 3, 3) float64
        ``H[t]`` with ``p_t ~ H[t] @ p_0`` (as :mod:`talkmesh.corpus.stabilize` and the demo truth give it).

    Returns
    -------
    ndarray, same shape as ``points``
    """
    points = np.asarray(points, np.float64)
    inverse = np.linalg.inv(np.asarray(homography, np.float64))
    homogeneous = np.concatenate([points, np.ones(points.shape[:-1] + (1,))], axis=-1)
    mapped = np.einsum("...ij,...kj->...ki", inverse, homogeneous)
    return mapped[..., :2] / mapped[..., 2:3]
