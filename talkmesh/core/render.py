"""Z-buffered triangle rasterizer and shader for the studio: pinhole camera, G-buffer, textured Blinn-Phong.

Conventions
-----------
Camera frame
    OpenCV: x right, y down, z forward (into the scene); the camera sits at the origin. Lengths are in the
    units of the vertices (the studio uses metres).
Pixel centres
    Pixel (row ``i``, column ``j``) has its centre at image coordinates ``(x, y) = (j, i)`` and covers
    ``[j - 0.5, j + 0.5) x [i - 0.5, i + 0.5)``. The image spans ``[-0.5, width - 0.5]`` horizontally.
    :meth:`Camera.project` and :func:`rasterize` share one projection routine, so a projected point lands
    exactly where the rasterizer puts it.
Coverage
    A pixel belongs to a triangle when its centre is inside. Centres exactly on an edge go to the triangle for
    which that edge is a top or left edge (the top-left rule), so triangles sharing an edge neither leave
    cracks nor cover a pixel twice.
Winding
    Front faces have their vertices counter-clockwise as the camera sees them; their right-hand normal
    ``(v1 - v0) x (v2 - v0)`` points toward the camera. :func:`vertex_normals` uses the same orientation.
Texture coordinates
    ``u`` runs along texture columns, ``v`` along texture rows: ``v = 0`` is the top edge of row 0 (the first
    row of the array, as images are stored by numpy and OpenCV), ``v = 1`` the bottom edge of the last row.
    This is the glTF convention; OBJ files count ``v`` from the bottom, so use ``1 - v_obj``. Texel ``(r, c)``
    has its centre at ``u = (c + 0.5) / width``, ``v = (r + 0.5) / height``; sampling is bilinear with
    clamp-to-edge.
Colour
    Textures, background and light colours are BGR (OpenCV order) floats in [0, 1]; the output is BGR uint8.
    No gamma conversion is applied: shading happens directly on the stored values.
"""
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from talkmesh.core.errors import InputError
from talkmesh.core.geometry import _as_array, _as_faces, vertex_normals

_MIN_DEPTH = 1e-9  # triangles with a vertex at or behind this depth are dropped (there is no near clipping)
_BAND_ROWS = 8  # image rows per parallel work item of the rasterizer


@dataclass(frozen=True)
class Camera:
    """Pinhole camera with the OpenCV frame and integer pixel centres (see the module docstring).

    Attributes
    ----------
    K : (3, 3) float64
        Intrinsics, ``[[fx, skew, cx], [0, fy, cy], [0, 0, 1]]``, in pixels.
    size : (int, int)
        Image ``(width, height)`` in pixels.
    """

    K: np.ndarray
    size: tuple

    @classmethod
    def default(cls, width, height, fov_deg=30.0):
        """Portrait-lens camera with square pixels and the principal point at the image centre.

        The default 30 degree horizontal field of view sees 32 cm across at 60 cm, so a 15-17 cm wide face
        at that distance fills about half the image width.

        Parameters
        ----------
        width, height : int
            Image size in pixels.
        fov_deg : float
            Horizontal field of view in degrees, edge to edge of the image.

        Returns
        -------
        Camera
        """
        focal_px = (width / 2.0) / np.tan(np.radians(fov_deg) / 2.0)
        K = np.array([[focal_px, 0.0, (width - 1) / 2.0],
                      [0.0, focal_px, (height - 1) / 2.0],
                      [0.0, 0.0, 1.0]])
        return cls(K=K, size=(int(width), int(height)))

    def scaled(self, factor):
        """The same camera sampling the same view with ``factor`` times as many pixels along each axis.

        Keeps the pixel-centre convention: output pixel ``j`` covers sub-pixels ``factor * j`` to
        ``factor * j + factor - 1``, so averaging ``factor x factor`` blocks gives this camera's image.

        Parameters
        ----------
        factor : int
            Scale, at least 1.

        Returns
        -------
        Camera
        """
        scale = np.array([[factor, 0.0, 0.5 * (factor - 1)], [0.0, factor, 0.5 * (factor - 1)], [0.0, 0.0, 1.0]])
        K = scale @ self.K
        return Camera(K=K, size=(self.size[0] * factor, self.size[1] * factor))

    def project(self, points_camera):
        """Pixel coordinates of points in the camera frame.

        Parameters
        ----------
        points_camera : (n, 3) float64
            Points with z > 0.

        Returns
        -------
        (n, 2) float64
            ``(x, y)`` image coordinates: x = column, y = row, pixel centres at integers.
        """
        points = np.ascontiguousarray(points_camera, dtype=np.float64).reshape(-1, 3)
        return _project_points(points, np.ascontiguousarray(self.K, dtype=np.float64))


@dataclass(frozen=True)
class GBuffer:
    """Per-pixel geometry from :func:`rasterize`, at ``supersample`` times the camera resolution.

    Attributes
    ----------
    depth : (H, W) float32
        Camera-frame z of the visible surface; ``inf`` where nothing is drawn.
    face_id : (H, W) int32
        Index of the visible triangle; -1 where nothing is drawn.
    barycentric : (H, W, 3) float32
        Perspective-correct weights of the visible triangle's three vertices (sum 1); 0 where nothing is drawn.
    supersample : int
        Sub-pixels per camera pixel along each axis.
    """

    depth: np.ndarray
    face_id: np.ndarray
    barycentric: np.ndarray
    supersample: int


@dataclass(frozen=True)
class DirectionalLight:
    """A light at infinity.

    Attributes
    ----------
    direction : (3,) float
        Direction from the surface toward the light, camera frame (normalised on use).
    colour : (3,) float
        BGR intensity.
    """

    direction: tuple
    colour: tuple = (1.0, 1.0, 1.0)


DEFAULT_LIGHTS = (
    DirectionalLight(direction=(-0.5, -0.6, -1.0), colour=(0.75, 0.75, 0.75)),  # key: upper left, front
    DirectionalLight(direction=(0.8, -0.1, -0.6), colour=(0.25, 0.25, 0.25)),  # fill: right
)


@njit(cache=True)
def _project_points(points, K):
    projected = np.empty((points.shape[0], 2))
    for i in range(points.shape[0]):
        x, y, z = points[i, 0], points[i, 1], points[i, 2]
        w = K[2, 0] * x + K[2, 1] * y + K[2, 2] * z
        projected[i, 0] = (K[0, 0] * x + K[0, 1] * y + K[0, 2] * z) / w
        projected[i, 1] = (K[1, 0] * x + K[1, 1] * y + K[1, 2] * z) / w
    return projected


@njit(cache=True)
def _triangle_bounds(vertices, faces, screen, cull_backfaces):
    """Screen bounding box (xmin, xmax, ymin, ymax) per triangle; NaN bounds mark triangles to skip."""
    bounds = np.full((faces.shape[0], 4), np.nan)
    for t in range(faces.shape[0]):
        i0, i1, i2 = faces[t, 0], faces[t, 1], faces[t, 2]
        if min(vertices[i0, 2], vertices[i1, 2], vertices[i2, 2]) <= _MIN_DEPTH:
            continue
        x0, y0 = screen[i0, 0], screen[i0, 1]
        x1, y1 = screen[i1, 0], screen[i1, 1]
        x2, y2 = screen[i2, 0], screen[i2, 1]
        signed_area = (x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0)
        if signed_area == 0.0 or (cull_backfaces and signed_area > 0.0):
            continue
        bounds[t, 0] = min(x0, x1, x2)
        bounds[t, 1] = max(x0, x1, x2)
        bounds[t, 2] = min(y0, y1, y2)
        bounds[t, 3] = max(y0, y1, y2)
    return bounds


@njit(cache=True, inline="always")
def _edge_setup(screen, start, end, orientation):
    """Edge start -> end of a triangle as (x origin, y origin, dx, dy, sign, owns ties).

    The edge function is evaluated from the lower vertex index to the higher one, whichever way the triangle
    runs along it, so the two triangles sharing an edge compute bit-identical values of opposite sign.
    """
    low, high, sign = start, end, orientation
    if start > end:
        low, high, sign = end, start, -orientation
    dx = screen[high, 0] - screen[low, 0]
    dy = screen[high, 1] - screen[low, 1]
    # Inward normal (sign * dy, -sign * dx): pointing right means a left edge, pointing down a top edge.
    owns_ties = sign * dy > 0.0 or (dy == 0.0 and -sign * dx > 0.0)
    return screen[low, 0], screen[low, 1], dx, dy, sign, owns_ties


@njit(cache=True, inline="always")
def _edge_span(first, last, py, x_origin, y_origin, dx, dy, sign):
    """Narrow the column range [first, last] of row py to where one edge function can be >= 0.

    Widened by a column on each side so rounding here never drops a pixel: the exact edge tests decide.
    """
    if dy == 0.0:
        return first, last
    # Clamped before the integer conversion, which a near-horizontal edge's huge crossing would overflow.
    crossing = min(max(x_origin + (py - y_origin) * dx / dy, first - 1.0), last + 1.0)
    if sign * dy > 0.0:
        return max(first, int(np.ceil(crossing)) - 1), last
    return first, min(last, int(np.floor(crossing)) + 1)


@njit(cache=True, inline="always")
def _draw_triangle(t, faces, vertices, screen, bounds, row_start, row_stop, depth, face_id, barycentric):
    """Z-test and write the pixels of triangle t whose centres are inside it, within rows [row_start, row_stop)."""
    width = depth.shape[1]
    # Clamped in floating point first: a vertex close to the camera can project far beyond any integer range.
    r0 = int(np.ceil(max(bounds[t, 2], row_start)))
    r1 = int(np.floor(min(bounds[t, 3], row_stop - 1)))
    c0 = int(np.ceil(max(bounds[t, 0], 0.0)))
    c1 = int(np.floor(min(bounds[t, 1], width - 1.0)))
    if r0 > r1 or c0 > c1:
        return
    i0, i1, i2 = faces[t, 0], faces[t, 1], faces[t, 2]
    x0, y0 = screen[i0, 0], screen[i0, 1]
    signed_area = (screen[i1, 0] - x0) * (screen[i2, 1] - y0) - (screen[i1, 1] - y0) * (screen[i2, 0] - x0)
    orientation = -1.0 if signed_area > 0.0 else 1.0  # makes every edge function positive inside
    # Edge k is opposite vertex k, so its edge function is proportional to barycentric weight k.
    ax, ay, adx, ady, asign, aowns = _edge_setup(screen, i1, i2, orientation)
    bx, by, bdx, bdy, bsign, bowns = _edge_setup(screen, i2, i0, orientation)
    cx, cy, cdx, cdy, csign, cowns = _edge_setup(screen, i0, i1, orientation)
    inverse_z0, inverse_z1, inverse_z2 = 1.0 / vertices[i0, 2], 1.0 / vertices[i1, 2], 1.0 / vertices[i2, 2]
    for row in range(r0, r1 + 1):
        py = float(row)
        first, last = _edge_span(c0, c1, py, ax, ay, adx, ady, asign)
        first, last = _edge_span(first, last, py, bx, by, bdx, bdy, bsign)
        first, last = _edge_span(first, last, py, cx, cy, cdx, cdy, csign)
        for col in range(first, last + 1):
            px = float(col)
            e0 = asign * ((px - ax) * ady - (py - ay) * adx)
            if e0 < 0.0 or (e0 == 0.0 and not aowns):
                continue
            e1 = bsign * ((px - bx) * bdy - (py - by) * bdx)
            if e1 < 0.0 or (e1 == 0.0 and not bowns):
                continue
            e2 = csign * ((px - cx) * cdy - (py - cy) * cdx)
            if e2 < 0.0 or (e2 == 0.0 and not cowns):
                continue
            # Screen-space weights -> perspective-correct ones: 1/z is linear on screen, attributes/z too.
            total = e0 + e1 + e2
            w0 = e0 / total * inverse_z0
            w1 = e1 / total * inverse_z1
            w2 = e2 / total * inverse_z2
            inverse_depth = w0 + w1 + w2
            z = 1.0 / inverse_depth
            stored_z = np.float32(z)  # compare at the buffer's precision so an exact tie keeps the first triangle
            if stored_z < depth[row, col]:
                depth[row, col] = stored_z
                face_id[row, col] = t
                barycentric[row, col, 0] = w0 * z
                barycentric[row, col, 1] = w1 * z
                barycentric[row, col, 2] = w2 * z


@njit(cache=True)
def _draw_band(row_start, row_stop, faces, vertices, screen, bounds, depth, face_id, barycentric):
    """Draw every triangle, in index order, into the image rows [row_start, row_stop)."""
    for t in range(faces.shape[0]):
        # NaN bounds (skipped triangles) fail both comparisons.
        if bounds[t, 3] >= row_start and bounds[t, 2] <= row_stop - 1:
            _draw_triangle(t, faces, vertices, screen, bounds, row_start, row_stop, depth, face_id, barycentric)


@njit(cache=True, parallel=True)
def _rasterize_kernel(vertices, faces, K, cull_backfaces, depth, face_id, barycentric):
    """Fill the G-buffer arrays, one band of rows per parallel work item (each pixel has one writer)."""
    screen = _project_points(vertices, K)
    bounds = _triangle_bounds(vertices, faces, screen, cull_backfaces)
    height = depth.shape[0]
    for band in prange((height + _BAND_ROWS - 1) // _BAND_ROWS):
        row_start = band * _BAND_ROWS
        _draw_band(row_start, min(height, row_start + _BAND_ROWS), faces, vertices, screen, bounds, depth, face_id,
                   barycentric)


def rasterize(camera, vertices_camera, faces, supersample=1, cull_backfaces=False):
    """Z-buffered rasterization of a triangle mesh into a G-buffer.

    Deterministic: bands of rows are drawn in parallel, each by one thread, triangles in index order, and the
    nearer surface wins (on an exact depth tie, the lower triangle index).

    Parameters
    ----------
    camera : Camera
    vertices_camera : (n, 3) float64
        Vertex positions in the camera frame. Triangles with a vertex at z <= 1e-9 are not drawn.
    faces : (m, 3) int
        Vertex indices per triangle.
    supersample : int
        Rasterize at this many sub-pixels per pixel along each axis (see :meth:`Camera.scaled`).
    cull_backfaces : bool
        Drop triangles whose vertices run clockwise on screen. Off by default, so surfaces seen from behind
        (the inside of the mouth cavity) are drawn.

    Returns
    -------
    GBuffer
        Arrays of shape (supersample * height, supersample * width).
    """
    vertices = _as_array(vertices_camera, np.float64, 3, "vertices_camera")
    faces = _as_faces(faces, len(vertices))
    if int(supersample) != supersample or supersample < 1:
        raise InputError("rasterize(supersample=...)", f"is {supersample!r}", "pass a whole number >= 1")
    supersample = int(supersample)
    sampling_camera = camera.scaled(supersample)
    width, height = sampling_camera.size
    # float32 buffers: half the memory traffic of float64, and ample for depth and interpolation weights.
    depth = np.full((height, width), np.inf, dtype=np.float32)
    face_id = np.full((height, width), -1, dtype=np.int32)
    barycentric = np.zeros((height, width, 3), dtype=np.float32)
    _rasterize_kernel(vertices, faces, np.ascontiguousarray(sampling_camera.K, dtype=np.float64),
                      bool(cull_backfaces), depth, face_id, barycentric)
    return GBuffer(depth=depth, face_id=face_id, barycentric=barycentric, supersample=supersample)


def interpolate(gbuffer, faces, attributes):
    """Perspective-correct per-pixel values of a per-vertex attribute.

    Parameters
    ----------
    gbuffer : GBuffer
    faces : (m, 3) int
        The triangles that were rasterized.
    attributes : (n, k) float
        Per-vertex values, for example texture uv (k = 2) or camera-frame positions (k = 3).

    Returns
    -------
    (H, W, k) float64
        Interpolated values at the G-buffer's resolution; 0 where nothing is drawn.
    """
    attributes = np.asarray(attributes, dtype=np.float64)
    attributes = attributes.reshape(len(attributes), -1)
    covered = gbuffer.face_id >= 0
    corners = attributes[np.asarray(faces)[gbuffer.face_id[covered]]]  # (p, 3, k)
    values = np.zeros(gbuffer.face_id.shape + (attributes.shape[1],))
    values[covered] = np.einsum("pc,pck->pk", gbuffer.barycentric[covered], corners)
    return values


@njit(cache=True, inline="always")
def _sample_bilinear(texture, u, v):
    """BGR of a (Ht, Wt, 3) texture at (u, v), clamp-to-edge, texel centres at (index + 0.5) / size."""
    height, width = texture.shape[0], texture.shape[1]
    x = min(max(u * width - 0.5, 0.0), width - 1.0)
    y = min(max(v * height - 0.5, 0.0), height - 1.0)
    c0 = min(int(x), max(width - 2, 0))
    r0 = min(int(y), max(height - 2, 0))
    c1 = min(c0 + 1, width - 1)
    r1 = min(r0 + 1, height - 1)
    fx = x - c0
    fy = y - r0
    w00 = (1.0 - fx) * (1.0 - fy)
    w01 = fx * (1.0 - fy)
    w10 = (1.0 - fx) * fy
    w11 = fx * fy
    return (w00 * texture[r0, c0, 0] + w01 * texture[r0, c1, 0] + w10 * texture[r1, c0, 0] + w11 * texture[r1, c1, 0],
            w00 * texture[r0, c0, 1] + w01 * texture[r0, c1, 1] + w10 * texture[r1, c0, 1] + w11 * texture[r1, c1, 1],
            w00 * texture[r0, c0, 2] + w01 * texture[r0, c1, 2] + w10 * texture[r1, c0, 2] + w11 * texture[r1, c1, 2])


@njit(cache=True, inline="always")
def _interpolate_unit(values, i0, i1, i2, w0, w1, w2, sign):
    """Normalised sign * (w0 values[i0] + w1 values[i1] + w2 values[i2]) of a (n, 3) array, as a tuple."""
    x = sign * (w0 * values[i0, 0] + w1 * values[i1, 0] + w2 * values[i2, 0])
    y = sign * (w0 * values[i0, 1] + w1 * values[i1, 1] + w2 * values[i2, 1])
    z = sign * (w0 * values[i0, 2] + w1 * values[i1, 2] + w2 * values[i2, 2])
    inverse_length = 1.0 / max(np.sqrt(x * x + y * y + z * z), 1e-12)
    return x * inverse_length, y * inverse_length, z * inverse_length


@njit(cache=True, inline="always")
def _power(base, exponent):
    """base ** exponent for base > 0, exponent >= 0; the whole part by squaring, several times faster than pow."""
    whole = int(exponent)
    result = base ** (exponent - whole) if exponent != whole else 1.0
    while whole:
        if whole & 1:
            result *= base
        base *= base
        whole >>= 1
    return result


@njit(cache=True, inline="always")
def _shade_sample(t, weights, vertices, faces, uv, normals, material_ids, textures, light_directions,
                  light_colours, ambient, specular, shininess):
    """BGR Blinn-Phong colour of one covered sub-pixel of triangle t, as a tuple."""
    i0, i1, i2 = faces[t, 0], faces[t, 1], faces[t, 2]
    w0, w1, w2 = weights[0], weights[1], weights[2]
    u = w0 * uv[i0, 0] + w1 * uv[i1, 0] + w2 * uv[i2, 0]
    v = w0 * uv[i0, 1] + w1 * uv[i1, 1] + w2 * uv[i2, 1]
    material = material_ids[t]
    blue, green, red = _sample_bilinear(textures[material], u, v)
    nx, ny, nz = _interpolate_unit(normals, i0, i1, i2, w0, w1, w2, 1.0)
    vx, vy, vz = _interpolate_unit(vertices, i0, i1, i2, w0, w1, w2, -1.0)  # toward the camera at the origin
    light_b, light_g, light_r = ambient[0], ambient[1], ambient[2]
    shine_b, shine_g, shine_r = 0.0, 0.0, 0.0
    for light in range(light_directions.shape[0]):
        lx, ly, lz = light_directions[light, 0], light_directions[light, 1], light_directions[light, 2]
        diffuse = nx * lx + ny * ly + nz * lz
        if diffuse <= 0.0:
            continue
        hx, hy, hz = lx + vx, ly + vy, lz + vz
        half_length = max(np.sqrt(hx * hx + hy * hy + hz * hz), 1e-12)
        alignment = (nx * hx + ny * hy + nz * hz) / half_length
        highlight = specular[material] * _power(alignment, shininess[material]) if alignment > 0.0 else 0.0
        light_b += light_colours[light, 0] * diffuse
        light_g += light_colours[light, 1] * diffuse
        light_r += light_colours[light, 2] * diffuse
        shine_b += light_colours[light, 0] * highlight
        shine_g += light_colours[light, 1] * highlight
        shine_r += light_colours[light, 2] * highlight
    return blue * light_b + shine_b, green * light_g + shine_g, red * light_r + shine_r


@njit(cache=True)
def _shade_row(row, face_id, barycentric, vertices, faces, uv, normals, material_ids, textures, light_directions,
               light_colours, ambient, specular, shininess, background, factor, image):
    """Shade the sub-pixels of image row `row` and write each pixel's factor x factor block mean, rounded."""
    sample_share = 1.0 / (factor * factor)
    for col in range(image.shape[1]):
        blue, green, red = 0.0, 0.0, 0.0
        for sub_row in range(row * factor, row * factor + factor):
            for sub_col in range(col * factor, col * factor + factor):
                t = face_id[sub_row, sub_col]
                if t < 0:
                    blue += background[row, col, 0]
                    green += background[row, col, 1]
                    red += background[row, col, 2]
                else:
                    b, g, r = _shade_sample(t, barycentric[sub_row, sub_col], vertices, faces, uv, normals,
                                            material_ids, textures, light_directions, light_colours, ambient,
                                            specular, shininess)
                    blue += b
                    green += g
                    red += r
        image[row, col, 0] = _to_byte(blue * sample_share)
        image[row, col, 1] = _to_byte(green * sample_share)
        image[row, col, 2] = _to_byte(red * sample_share)


@njit(cache=True, parallel=True)
def _shade_kernel(face_id, barycentric, vertices, faces, uv, normals, material_ids, textures, light_directions,
                  light_colours, ambient, specular, shininess, background, factor, image):
    """Shade the G-buffer into image, one row per parallel work item."""
    for row in prange(image.shape[0]):
        _shade_row(row, face_id, barycentric, vertices, faces, uv, normals, material_ids, textures, light_directions,
                   light_colours, ambient, specular, shininess, background, factor, image)


@njit(cache=True)
def _to_byte(value):
    return np.uint8(np.floor(min(max(value, 0.0), 1.0) * 255.0 + 0.5))


def shade(gbuffer, vertices_camera, faces, uv, normals, material_ids, textures, lights=DEFAULT_LIGHTS,
          ambient=0.25, specular=0.1, shininess=32.0, background=(0.0, 0.0, 0.0)):
    """Textured Lambert + Blinn-Phong shading of a G-buffer, averaged down to the camera resolution.

    Per sub-pixel: ``albedo * (ambient + sum_l colour_l * max(n.l, 0)) + sum_l colour_l * specular *
    max(n.h, 0) ** shininess`` (lit side only), with the perspective-correct interpolated normal ``n``, the
    direction to the camera ``v`` and ``h = normalize(l + v)``. Each pixel is the mean of its
    ``supersample x supersample`` sub-pixels (area-averaging anti-aliasing), then rounded to uint8.

    Parameters
    ----------
    gbuffer : GBuffer
        From :func:`rasterize` with the same vertices and faces.
    vertices_camera : (n, 3) float64
        Vertex positions in the camera frame.
    faces : (m, 3) int
    uv : (n, 2) float
        Texture coordinates in [0, 1] (``v = 0`` is the texture's first row; see the module docstring).
    normals : (n, 3) float
        Vertex normals in the camera frame (normalised on use), for example from :func:`vertex_normals`.
    material_ids : (m,) int
        Index into ``textures`` per triangle.
    textures : sequence of (Ht, Wt, 3) float32
        BGR albedo in [0, 1], one per material; sizes may differ. Each new number of materials compiles the
        shading kernel once more (a few seconds; then cached on disk).
    lights : sequence of DirectionalLight
    ambient : float or (3,) float
        BGR ambient light.
    specular, shininess : float or (materials,) float
        Blinn-Phong highlight strength and exponent, one value for all materials or one per material.
    background : (3,) float or (height, width, 3) float
        BGR colour in [0, 1], or an image of the camera's size.

    Returns
    -------
    (height, width, 3) uint8
        BGR image at the camera resolution.
    """
    factor = gbuffer.supersample
    sub_height, sub_width = gbuffer.face_id.shape
    height, width = sub_height // factor, sub_width // factor
    vertices = _as_array(vertices_camera, np.float64, 3, "vertices_camera")
    faces = _as_faces(faces, len(vertices))
    uv = _as_array(uv, np.float64, 2, "uv", rows=len(vertices))
    normals = _as_array(normals, np.float64, 3, "normals", rows=len(vertices))
    material_ids = np.ascontiguousarray(material_ids, dtype=np.int32)
    textures = _as_texture_tuple(textures)
    if material_ids.shape != (len(faces),):
        raise InputError("shade(material_ids=...)", f"has shape {material_ids.shape}, expected ({len(faces)},)",
                         "give one material index per triangle")
    if len(material_ids) and (material_ids.min() < 0 or material_ids.max() >= len(textures)):
        raise InputError("shade(material_ids=...)", f"indexes outside the {len(textures)} textures given",
                         "give one texture per material index")
    light_directions = np.array([light.direction for light in lights], dtype=np.float64).reshape(-1, 3)
    light_directions /= np.linalg.norm(light_directions, axis=1, keepdims=True)
    light_colours = np.array([light.colour for light in lights], dtype=np.float64).reshape(-1, 3)
    ambient = np.broadcast_to(np.asarray(ambient, dtype=np.float64), (3,)).copy()
    specular = np.broadcast_to(np.asarray(specular, dtype=np.float64), (len(textures),)).copy()
    shininess = np.broadcast_to(np.asarray(shininess, dtype=np.float64), (len(textures),)).copy()
    if (shininess < 0).any() or not np.isfinite(shininess).all():
        raise InputError("shade(shininess=...)", f"is {shininess}", "give finite Blinn-Phong exponents >= 0")
    background = np.asarray(background, dtype=np.float32)
    if background.shape == (3,):
        background = np.broadcast_to(background, (height, width, 3))
    elif background.shape != (height, width, 3):
        raise InputError("shade(background=...)", f"has shape {background.shape}",
                         f"give a BGR colour (3,) or an image of shape ({height}, {width}, 3)")
    image = np.empty((height, width, 3), dtype=np.uint8)
    _shade_kernel(gbuffer.face_id, gbuffer.barycentric, vertices, faces, uv, normals, material_ids, textures,
                  light_directions, light_colours, ambient, specular, shininess,
                  np.ascontiguousarray(background), factor, image)
    return image


def render(camera, vertices_camera, faces, uv, material_ids, textures, normals=None, lights=DEFAULT_LIGHTS,
           ambient=0.25, specular=0.1, shininess=32.0, supersample=1, background=(0.0, 0.0, 0.0),
           cull_backfaces=False):
    """Rasterize and shade a textured mesh in one call.

    Parameters
    ----------
    camera : Camera
    vertices_camera : (n, 3) float64
        Vertex positions in the camera frame.
    faces : (m, 3) int
    uv : (n, 2) float
        Texture coordinates in [0, 1].
    material_ids : (m,) int
        Index into ``textures`` per triangle.
    textures : sequence of (Ht, Wt, 3) float32
        BGR albedo in [0, 1], one per material.
    normals : (n, 3) float, optional
        Vertex normals in the camera frame; area-weighted normals of the mesh when omitted.
    lights, ambient, specular, shininess, background
        As in :func:`shade`.
    supersample, cull_backfaces
        As in :func:`rasterize`.

    Returns
    -------
    (height, width, 3) uint8
        BGR image. Call :func:`rasterize` and :func:`shade` instead to keep the G-buffer.
    """
    if normals is None:
        normals = vertex_normals(vertices_camera, faces)
    gbuffer = rasterize(camera, vertices_camera, faces, supersample=supersample, cull_backfaces=cull_backfaces)
    return shade(gbuffer, vertices_camera, faces, uv, normals, material_ids, textures, lights=lights,
                 ambient=ambient, specular=specular, shininess=shininess, background=background)


def _as_texture_tuple(textures):
    # A tuple of arrays reaches numba without the per-call cost of building a typed list.
    texture_tuple = tuple(np.ascontiguousarray(texture, dtype=np.float32) for texture in textures)
    if not texture_tuple:
        raise InputError("render textures", "is empty", "give at least one texture")
    for index, texture in enumerate(texture_tuple):
        if texture.ndim != 3 or texture.shape[2] != 3 or min(texture.shape[:2]) < 1:
            raise InputError(f"render texture {index}", f"has shape {texture.shape}, expected (Ht, Wt, 3)",
                             "give BGR float32 images in [0, 1]")
    return texture_tuple
