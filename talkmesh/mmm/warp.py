"""MMM synthesis (``reference/algorithms.md`` 3.4): the synthetic flow, its inversion and the prototype warps
and blend as numba kernels, and the forward (splatting) form kept for checking.
"""
import logging

import cv2
import numba
import numpy as np

from talkmesh.core.progress import Progress
from talkmesh.mmm.morphable import to_uint8_image

log = logging.getLogger("talkmesh")

# Fast-math without reassociation or contraction (fused multiply-add): with them, the kernels numba compiles in the
# process and those it loads from its cache gave other bits (the corpus's first frame analyzed 8e-6 apart), so a
# run's results hung on which job compiled first; with these flags the two agree, at the same speed.
FASTMATH = {"nnan", "ninf", "nsz", "arcp", "afn"}


@numba.njit(cache=True, fastmath=FASTMATH)
def _bilinear(field, x, y, channel):
    height, width = field.shape[0], field.shape[1]
    x = min(max(x, 0.0), width - 1.0)
    y = min(max(y, 0.0), height - 1.0)
    x0 = min(int(x), width - 2) if width > 1 else 0
    y0 = min(int(y), height - 2) if height > 1 else 0
    fx, fy = x - x0, y - y0
    x1, y1 = min(x0 + 1, width - 1), min(y0 + 1, height - 1)
    return ((1 - fy) * ((1 - fx) * field[y0, x0, channel] + fx * field[y0, x1, channel])
            + fy * ((1 - fx) * field[y1, x0, channel] + fx * field[y1, x1, channel]))


@numba.njit(cache=True, fastmath=FASTMATH)
def _rasterized_inverse(flow_field, inverse, covered):
    """Start values of ``B``: the map ``p -> p + C(p)`` drawn triangle by triangle, each pixel it covers given
    the point of the reference cell it comes from (barycentric, so exact for a piecewise linear map).

    Where the lips part, a reference cell a pixel tall spreads over the whole mouth opening, and the Newton
    steps from ``s - C(s)`` land on the wrong lip (the map there is far from the identity): drawing the
    triangles finds every covered pixel's cell directly. Triangles the map turns over (folds) are skipped.
    Fills ``inverse`` (h, w, 2) and ``covered`` (h, w) bool where some triangle covers the pixel.
    """
    height, width = flow_field.shape[0], flow_field.shape[1]
    for y in range(height - 1):
        for x in range(width - 1):
            for triangle in range(2):
                if triangle == 0:
                    ax, ay, bx, by, cx, cy = x, y, x + 1, y, x, y + 1
                else:
                    ax, ay, bx, by, cx, cy = x + 1, y, x + 1, y + 1, x, y + 1
                # where the corners go; the triangles above are counter-clockwise in image axes (area > 0)
                qax, qay = ax + flow_field[ay, ax, 0], ay + flow_field[ay, ax, 1]
                qbx, qby = bx + flow_field[by, bx, 0], by + flow_field[by, bx, 1]
                qcx, qcy = cx + flow_field[cy, cx, 0], cy + flow_field[cy, cx, 1]
                area = (qbx - qax) * (qcy - qay) - (qcx - qax) * (qby - qay)
                if area <= 1e-9:
                    continue  # folded or collapsed
                x0 = max(int(np.ceil(min(qax, qbx, qcx))), 0)
                x1 = min(int(np.floor(max(qax, qbx, qcx))), width - 1)
                y0 = max(int(np.ceil(min(qay, qby, qcy))), 0)
                y1 = min(int(np.floor(max(qay, qby, qcy))), height - 1)
                for sy in range(y0, y1 + 1):
                    for sx in range(x0, x1 + 1):
                        # barycentric coordinates of (sx, sy) in the mapped triangle
                        wb = ((sx - qax) * (qcy - qay) - (qcx - qax) * (sy - qay)) / area
                        wc = ((qbx - qax) * (sy - qay) - (sx - qax) * (qby - qay)) / area
                        wa = 1.0 - wb - wc
                        if wa < -1e-6 or wb < -1e-6 or wc < -1e-6:
                            continue
                        inverse[sy, sx, 0] = wa * ax + wb * bx + wc * cx - sx
                        inverse[sy, sx, 1] = wa * ay + wb * by + wc * cy - sy
                        covered[sy, sx] = True


@numba.njit(cache=True, fastmath=FASTMATH)
def _invert_flow(flow_field, iterations):
    """``B`` with ``s = p + C(p)`` for ``p = s + B(s)``, by damped Newton steps on ``p + C(p) - s = 0``.

    Newton rather than the plain fixed point ``B(s) = -C(s + B(s))``: the mouth's flows expand by up to 3-4x
    where the lips part (``dC/dy`` > 1), where the fixed point diverges although the map is invertible. The
    steps start from `_rasterized_inverse` where it covers the pixel (inside an open mouth a start at
    ``s - C(s)`` converges to a point on the lips, up to 12 px off, and the lips' colour fills the opening),
    else from ``s - C(s)``; the start is kept if the steps do not improve on it.
    """
    height, width = flow_field.shape[0], flow_field.shape[1]
    inverse = np.empty_like(flow_field)
    covered = np.zeros((height, width), np.bool_)
    start = np.zeros_like(flow_field)
    _rasterized_inverse(flow_field, start, covered)
    step_size = 0.5
    for y in range(height):
        for x in range(width):
            if covered[y, x]:
                px, py = x + start[y, x, 0], y + start[y, x, 1]
            else:
                px = x - _bilinear(flow_field, x, y, 0)
                py = y - _bilinear(flow_field, x, y, 1)
            best_x, best_y, best = px, py, 1e30
            for _ in range(iterations + 1):
                rx = px + _bilinear(flow_field, px, py, 0) - x
                ry = py + _bilinear(flow_field, px, py, 1) - y
                residual = rx * rx + ry * ry
                if residual < best:
                    best_x, best_y, best = px, py, residual
                if residual < 1e-6:
                    break
                a = 1 + (_bilinear(flow_field, px + step_size, py, 0)
                         - _bilinear(flow_field, px - step_size, py, 0)) / (2 * step_size)
                b = (_bilinear(flow_field, px, py + step_size, 0)
                     - _bilinear(flow_field, px, py - step_size, 0)) / (2 * step_size)
                c = (_bilinear(flow_field, px + step_size, py, 1)
                     - _bilinear(flow_field, px - step_size, py, 1)) / (2 * step_size)
                d = 1 + (_bilinear(flow_field, px, py + step_size, 1)
                         - _bilinear(flow_field, px, py - step_size, 1)) / (2 * step_size)
                determinant = a * d - b * c
                if determinant > 0.05:
                    dx = (d * rx - b * ry) / determinant
                    dy = (-c * rx + a * ry) / determinant
                else:  # folded or degenerate here: fall back to a fixed-point step
                    dx, dy = rx, ry
                px = min(max(px - dx, -1.0), width + 0.0)
                py = min(max(py - dy, -1.0), height + 0.0)
            inverse[y, x, 0] = best_x - x
            inverse[y, x, 1] = best_y - y
    return inverse


@numba.njit(cache=True, fastmath=FASTMATH, inline="always")
def _corner(size, coordinate):
    """Clamped bilinear cell of a coordinate on an axis of ``size`` samples: (lower index, fraction)."""
    coordinate = min(max(coordinate, 0.0), size - 1.0)
    lower = min(int(coordinate), max(size - 2, 0))
    return lower, coordinate - lower


@numba.njit(cache=True, fastmath=FASTMATH, inline="always")
def _bilinear_sample(field, i, channel, x0, y0, wide, tall, w00, w01, w10, w11):
    """Bilinear value of prototype ``i``'s ``channel`` of a pixel-major field (h, w, N, c) at a cell's weights."""
    return (w00 * field[y0, x0, i, channel] + w01 * field[y0, x0 + wide, i, channel]
            + w10 * field[y0 + tall, x0, i, channel] + w11 * field[y0 + tall, x0 + wide, i, channel])


@numba.njit(cache=True, fastmath=FASTMATH, parallel=True)
def _warp_and_blend(inverse, flows, images, weights, out):
    """``out(s) = sum_i w_i I_i(p + C_i(p))`` with ``p = s + B(s)``: every prototype warped, blended.

    ``flows`` (h, w, N, 2) float32 and ``images`` (h, w, N, 3) uint8 are pixel-major, so that the N samples
    of one output pixel are near one another in memory (3x faster than prototype-major here); ``weights``
    (N,) already include the 1/255 of the uint8 images.
    """
    height, width, count = out.shape[0], out.shape[1], flows.shape[2]
    wide, tall = min(1, width - 1), min(1, height - 1)
    for y in numba.prange(height):
        for x in range(width):
            px, py = x + inverse[y, x, 0], y + inverse[y, x, 1]
            x0, fx = _corner(width, px)
            y0, fy = _corner(height, py)
            w00, w01, w10, w11 = (1 - fx) * (1 - fy), fx * (1 - fy), (1 - fx) * fy, fx * fy
            r, g, b = 0.0, 0.0, 0.0
            for i in range(count):
                weight = weights[i]
                if weight == 0.0:
                    continue
                qx = px + _bilinear_sample(flows, i, 0, x0, y0, wide, tall, w00, w01, w10, w11)
                qy = py + _bilinear_sample(flows, i, 1, x0, y0, wide, tall, w00, w01, w10, w11)
                u0, gx = _corner(width, qx)
                v0, gy = _corner(height, qy)
                a00, a01 = weight * (1 - gx) * (1 - gy), weight * gx * (1 - gy)
                a10, a11 = weight * (1 - gx) * gy, weight * gx * gy
                r += (a00 * images[v0, u0, i, 0] + a01 * images[v0, u0 + wide, i, 0]
                      + a10 * images[v0 + tall, u0, i, 0] + a11 * images[v0 + tall, u0 + wide, i, 0])
                g += (a00 * images[v0, u0, i, 1] + a01 * images[v0, u0 + wide, i, 1]
                      + a10 * images[v0 + tall, u0, i, 1] + a11 * images[v0 + tall, u0 + wide, i, 1])
                b += (a00 * images[v0, u0, i, 2] + a01 * images[v0, u0 + wide, i, 2]
                      + a10 * images[v0 + tall, u0, i, 2] + a11 * images[v0 + tall, u0 + wide, i, 2])
            out[y, x, 0] = r
            out[y, x, 1] = g
            out[y, x, 2] = b


@numba.njit(cache=True, fastmath=FASTMATH)
def _warp_each(inverse, flows, images, out):
    """``out[s, c, i] = I_i(p + C_i(p))[c] / 255`` with ``p = s + B(s)``: every prototype, pixel-major.

    Serial: the analysis runs in parallel over frame chunks instead (many short parallel regions per frame
    stall on a shared machine, and compile slowly).

    ``out`` is (h, w, 3, N) float32, so that rows of pixels are the analysis's design matrix as they stand.
    """
    height, width, count = out.shape[0], out.shape[1], out.shape[3]
    wide, tall = min(1, width - 1), min(1, height - 1)
    scale = np.float32(1.0 / 255.0)
    for y in range(height):
        for x in range(width):
            px, py = x + inverse[y, x, 0], y + inverse[y, x, 1]
            x0, fx = _corner(width, px)
            y0, fy = _corner(height, py)
            w00, w01, w10, w11 = (1 - fx) * (1 - fy), fx * (1 - fy), (1 - fx) * fy, fx * fy
            for i in range(count):
                qx = px + _bilinear_sample(flows, i, 0, x0, y0, wide, tall, w00, w01, w10, w11)
                qy = py + _bilinear_sample(flows, i, 1, x0, y0, wide, tall, w00, w01, w10, w11)
                u0, gx = _corner(width, qx)
                v0, gy = _corner(height, qy)
                a00, a01 = scale * (1 - gx) * (1 - gy), scale * gx * (1 - gy)
                a10, a11 = scale * (1 - gx) * gy, scale * gx * gy
                for channel in range(3):
                    out[y, x, channel, i] = (a00 * images[v0, u0, i, channel]
                                             + a01 * images[v0, u0 + wide, i, channel]
                                             + a10 * images[v0 + tall, u0, i, channel]
                                             + a11 * images[v0 + tall, u0 + wide, i, channel])


def _synthesis_arrays(model):
    """Pixel-major flows (h, w, N, 2) float32 and uint8 images (h, w, N, 3), made once per model."""
    cache = model.__dict__.get("_synthesis_cache")
    if cache is None:
        flows = np.ascontiguousarray(model.prototype_flows.transpose(1, 2, 0, 3), dtype=np.float32)
        images = np.ascontiguousarray(to_uint8_image(model.prototype_images).transpose(1, 2, 0, 3))
        cache = model.__dict__["_synthesis_cache"] = (flows, images)
    return cache


def synthetic_flow(model, alpha):
    """``C^s`` (h, w, 2) float32 on the reference grid for shape coordinates ``alpha`` (Ks,)."""
    width, height = model.size
    alpha = np.asarray(alpha, np.float32)
    return (model.shape_mean + model.shape_basis @ alpha).reshape(height, width, 2)


def synthesize(model, alpha, beta, method="backward", inverse_iterations=10, weight_threshold=0.0):
    """A mouth crop from shape and texture coordinates: every prototype warped to the synthetic shape, blended.

    Parameters
    ----------
    model : MorphableModel
    alpha : (Ks,) float
        Shape coordinates.
    beta : (Kt,) float
        Texture coordinates.
    method : {"backward", "forward"}
        ``"backward"`` (default, fast): the synthetic flow inverted once by fixed-point iteration, then each
        prototype sampled along ``p -> p + C_i(p)``; no holes arise. ``"forward"``: the literal re-oriented
        flows ``D_i = W(C^s - C_i, C_i)`` and prototypes ``W(I_i, D_i)`` by bilinear splatting, with hole
        filling; about 10x slower, differs only where warps fold.
    inverse_iterations : int
        Fixed-point iterations of the flow inversion (backward method).
    weight_threshold : float
        Prototypes whose |blending weight| is at most this are skipped (0 keeps every non-zero one).

    Returns
    -------
    (h, w, 3) float32
        BGR in [0, 1] (not clipped: blending weights may be negative).
    """
    flow_field = synthetic_flow(model, alpha)
    weights = model.texture_weights(beta)
    if method == "forward":
        return _synthesize_forward(model, flow_field, weights)
    if method != "backward":
        raise ValueError(f"unknown synthesis method {method!r}; use 'backward' or 'forward'")
    inverse = _invert_flow(flow_field, int(inverse_iterations))
    weights = np.where(np.abs(weights) > weight_threshold, weights / 255.0, 0.0).astype(np.float32)
    flows, images = _synthesis_arrays(model)
    out = np.empty(model.prototype_images.shape[1:], np.float32)
    _warp_and_blend(inverse, flows, images, weights, out)
    return out


def synthesize_sequence(model, parameters, method="backward", task="mmm synthesis"):
    """Mouth crops of a parameter trajectory.

    Parameters
    ----------
    parameters : (T, Ks + Kt) float

    Yields
    ------
    (h, w, 3) float32
    """
    parameters = np.asarray(parameters, np.float64)
    progress = Progress(task, len(parameters))
    for row in parameters:
        alpha, beta = model.split(row)
        yield synthesize(model, alpha, beta, method=method)
        progress.update()
    progress.close()


def _splat(values, displacement, weight_out=None):
    """Forward warp by bilinear splatting: the value at q moves to ``q + D(q)``. Returns (sum, weight)."""
    height, width = displacement.shape[:2]
    grid_y, grid_x = np.mgrid[0:height, 0:width].astype(np.float32)
    tx, ty = (grid_x + displacement[..., 0]).ravel(), (grid_y + displacement[..., 1]).ravel()
    x0, y0 = np.floor(tx).astype(np.int64), np.floor(ty).astype(np.int64)
    fx, fy = tx - x0, ty - y0
    channels = values.reshape(height * width, -1)
    total = np.zeros((height * width, channels.shape[1]))
    weight = np.zeros(height * width)
    for dx, dy, w in ((0, 0, (1 - fx) * (1 - fy)), (1, 0, fx * (1 - fy)), (0, 1, (1 - fx) * fy), (1, 1, fx * fy)):
        xs, ys = x0 + dx, y0 + dy
        inside = (xs >= 0) & (xs < width) & (ys >= 0) & (ys < height)
        index = (ys * width + xs)[inside]
        weight += np.bincount(index, w[inside], height * width)
        for c in range(channels.shape[1]):
            total[:, c] += np.bincount(index, w[inside] * channels[inside, c], height * width)
    return total.reshape(height, width, -1), weight.reshape(height, width)


def _fill_holes(total, weight, threshold=1e-3):
    """Normalize splatted values and fill empty pixels by normalized convolution over a pyramid of blurs."""
    filled = total / np.maximum(weight, threshold)[..., None]
    known = weight > threshold
    if known.all():
        return filled
    value, confidence = total.copy(), weight.copy()
    sigma = 1.0
    result = filled.copy()
    missing = ~known
    while missing.any() and sigma < max(weight.shape):
        blurred_value = np.stack([cv2.GaussianBlur(value[..., c], (0, 0), sigma) for c in range(value.shape[2])], -1)
        blurred_weight = cv2.GaussianBlur(confidence, (0, 0), sigma)
        reached = missing & (blurred_weight > threshold)
        result[reached] = blurred_value[reached] / blurred_weight[reached][:, None]
        missing &= ~reached
        sigma *= 2
    return result


def _synthesize_forward(model, flow_field, weights):
    out = np.zeros(model.prototype_images.shape[1:], np.float64)
    for i in np.flatnonzero(weights != 0):
        prototype_flow = model.prototype_flows[i]
        total, weight = _splat(flow_field - prototype_flow, prototype_flow)
        reoriented = _fill_holes(total, weight).astype(np.float32)
        total, weight = _splat(model.prototype_images[i], reoriented)
        out += weights[i] * _fill_holes(total, weight)
    return out.astype(np.float32)
