"""Template windows around the points: their appearance, weights and inverse-compositional alignment.
"""
import cv2
import numpy as np


def _sample_image(image, coordinates):
    """Bilinear samples of ``image`` at (n, k, 2) coordinates: (n, k) float32."""
    return cv2.remap(image, np.ascontiguousarray(coordinates[..., 0], dtype=np.float32),
                     np.ascontiguousarray(coordinates[..., 1], dtype=np.float32), cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_REPLICATE)


def _window_weights(offsets, patches, sides, lip_ids, lip_band):
    """(n, k) weights of each point's window: its own side only for boundary points (``sides``: id -> signs),
    and for the inner lips only pixels of lip colour (within ``lip_band`` of the side's median gray level),
    so the cavity, teeth and tongue next to the lip never count."""
    weights = np.ones(patches.shape, np.float32)
    for row, (x_sign, y_sign) in sides.items():
        if x_sign:
            weights[row] *= offsets[:, 0] * x_sign > 0
        if y_sign:
            weights[row] *= offsets[:, 1] * y_sign > 0
        if row in lip_ids:
            lip = np.median(patches[row][weights[row] > 0])
            weights[row] *= np.abs(patches[row] - lip) <= lip_band * lip
    return weights


class _Template:
    """The keyframe's appearance around each point, for inverse-compositional affine Lucas-Kanade.

    The warp of point i maps a window offset d (pixels) to ``centre_i + A_i d`` in the current frame; a
    gain and a bias absorb shading changes. Steepest-descent images and the Gauss-Newton operator
    ``(J^T W J)^-1 J^T W`` depend on the template only, so they are computed once per keyframe and every
    iteration costs one bilinear sampling of the current frame and one matrix-vector product.
    """

    def __init__(self, frame, points, settings, point_levels, sides, lip_ids):
        self.points = np.asarray(points, np.float64)
        self.point_levels = point_levels
        half = settings.window_px // 2
        grid = np.arange(-half, half + 1, dtype=np.float32)
        xs, ys = np.meshgrid(grid, grid)
        self.offsets = np.stack([xs.ravel(), ys.ravel()], -1)
        self.levels = []
        for level in range(int(point_levels.max()) + 1):
            scale = 2.0 ** level
            image, gradient_x, gradient_y = frame.levels[level]
            # pixel centres at integers on every level: x_level = (x + 0.5) / scale - 0.5
            at = ((self.points + 0.5) / scale - 0.5).astype(np.float32)[:, None] + self.offsets[None]
            patches = _sample_image(image, at)
            gx, gy = _sample_image(gradient_x, at), _sample_image(gradient_y, at)
            weights = _window_weights(self.offsets, patches, sides, lip_ids, settings.lip_band)
            dx, dy = self.offsets[None, :, 0], self.offsets[None, :, 1]
            jacobian = np.stack([gx * dx, gx * dy, gy * dx, gy * dy, gx, gy, patches, np.ones_like(patches)], -1)
            weighted = (weights[..., None] * jacobian).transpose(0, 2, 1)  # (n, 8, k)
            hessian = (weighted @ jacobian).astype(np.float64)
            smallest = np.linalg.eigvalsh(hessian[:, 4:6, 4:6])[:, 0] / weights.sum(axis=1)
            hessian += 1e-3 * np.eye(8)
            operator = (np.linalg.inv(hessian).astype(np.float32) @ weighted)
            self.levels.append((patches, weights, operator, smallest > settings.min_texture ** 2 / 64))

    def track(self, frame, start, affine, settings, rows=None):
        """Align the windows of points ``rows`` (default: all) with ``frame`` from ``start`` (r, 2) and
        ``affine`` (r, 2, 2).

        Returns (points (r, 2), affine (r, 2, 2), weighted normalized correlation (r,), ok (r,)).
        """
        rows = np.arange(len(self.points)) if rows is None else np.asarray(rows)
        centres = np.asarray(start, np.float64).copy()
        affine = np.asarray(affine, np.float64).copy()
        ok = np.ones(len(centres), bool)
        for level in range(len(self.levels) - 1, -1, -1):
            scale = 2.0 ** level
            patches, _, operator, textured = self.levels[level]
            active = np.flatnonzero(self.point_levels[rows] >= level)
            ok[active] &= textured[rows[active]]
            at_level = (centres + 0.5) / scale - 0.5
            _align_windows(frame.levels[level][0], at_level, affine, active, patches[rows[active]],
                           operator[rows[active]], self.offsets, settings.iterations, settings.epsilon_px / scale)
            centres = (at_level + 0.5) * scale - 0.5
        patches, weights = self.levels[0][0][rows], self.levels[0][1][rows]
        warped = _sample_warped(frame.levels[0][0], centres, affine, self.offsets)
        return centres, affine, _weighted_correlation(warped, patches, weights), ok & np.isfinite(centres).all(axis=1)


def _align_windows(image, centres, affine, rows, patches, operator, offsets, iterations, epsilon_px):
    """Inverse-compositional Gauss-Newton on one pyramid level, in place: windows ``rows`` (a,) of ``centres``
    (n, 2) and ``affine`` (n, 2, 2) move until their shift is under ``epsilon_px`` and their affine step
    under 1e-3, or for ``iterations`` steps.

    ``patches`` (a, k) and ``operator`` (a, 8, k) are the template's for those windows; the windows still
    moving are kept in compact arrays, written back only when some of them stop, so an iteration gathers
    nothing.
    """
    centre, warp = centres[rows], affine[rows]
    gain = np.zeros((len(rows), 1), np.float32)
    bias = np.zeros((len(rows), 1), np.float32)
    for _ in range(iterations if len(rows) else 0):
        residual = _sample_warped(image, centre, warp, offsets) - (1 + gain) * patches - bias
        step = (operator @ residual[..., None])[..., 0].astype(np.float64)
        shift = np.clip(step[:, 4:6], -1.0, 1.0)
        # inverse composition: W <- W o dW^-1
        warp = warp @ _invert_2x2(np.eye(2) + step[:, :4].reshape(-1, 2, 2))
        centre = centre - np.einsum("nij,nj->ni", warp, shift)
        gain += step[:, 6:7]
        bias += step[:, 7:8]
        moving = (np.abs(shift).max(axis=1) >= epsilon_px) | (np.abs(step[:, :4]).max(axis=1) >= 1e-3)
        if not moving.all():
            centres[rows], affine[rows] = centre, warp
            rows, centre, warp, gain, bias = rows[moving], centre[moving], warp[moving], gain[moving], bias[moving]
            patches, operator = patches[moving], operator[moving]
            if not len(rows):
                return
    centres[rows], affine[rows] = centre, warp


def _sample_warped(image, centres, affine, offsets):
    """Bilinear samples of ``image`` where window ``offsets`` (k, 2) land under ``centres + affine @ offset``
    (centres (n, 2), affine (n, 2, 2)): (n, k) float32."""
    centres, affine = centres.astype(np.float32), affine.astype(np.float32)
    x, y = offsets[:, 0], offsets[:, 1]
    return cv2.remap(image, centres[:, :1] + affine[:, 0, :1] * x + affine[:, 0, 1:] * y,
                     centres[:, 1:] + affine[:, 1, :1] * x + affine[:, 1, 1:] * y, cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_REPLICATE)


def _invert_2x2(matrices):
    """Inverses of (n, 2, 2) matrices in closed form."""
    inverse = np.empty_like(matrices)
    inverse[:, 0, 0], inverse[:, 1, 1] = matrices[:, 1, 1], matrices[:, 0, 0]
    inverse[:, 0, 1], inverse[:, 1, 0] = -matrices[:, 0, 1], -matrices[:, 1, 0]
    return inverse / (matrices[:, 0, 0] * matrices[:, 1, 1] - matrices[:, 0, 1] * matrices[:, 1, 0])[:, None, None]


def _weighted_correlation(first, second, weights):
    """Weighted normalized cross-correlation of (n, k) patches: (n,)."""
    total = weights.sum(axis=1, keepdims=True)
    first = first - (weights * first).sum(axis=1, keepdims=True) / total
    second = second - (weights * second).sum(axis=1, keepdims=True) / total
    return (weights * first * second).sum(axis=1) / np.sqrt(
        (weights * first ** 2).sum(axis=1) * (weights * second ** 2).sum(axis=1) + 1e-9)
