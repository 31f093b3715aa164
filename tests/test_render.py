"""Tests for talkmesh.core.render: coverage rules, z-buffer, perspective-correct interpolation, shading, determinism."""
import numba
import numpy as np
import pytest

from talkmesh.core.errors import InputError
from talkmesh.core.geometry import vertex_normals
from talkmesh.core.render import Camera, DirectionalLight, interpolate, rasterize, render, shade

WHITE = np.ones((2, 2, 3), dtype=np.float32)


def pixel_camera(width, height):
    """Camera with identity intrinsics: a vertex (x, y, 1) projects exactly to pixel coordinates (x, y)."""
    return Camera(K=np.eye(3), size=(width, height))


def on_screen(points_xy, depth=1.0):
    """(n, 3) vertices for pixel_camera at the given pixel coordinates (n, 2)."""
    points_xy = np.asarray(points_xy, dtype=np.float64)
    return np.column_stack([points_xy * depth, np.full(len(points_xy), depth)])


def pixel_centres(width, height):
    rows, cols = np.mgrid[0:height, 0:width]
    return cols.astype(np.float64), rows.astype(np.float64)


def edge_values(corners, x, y):
    """Signed edge functions (3, H, W) of a screen triangle (3, 2), positive inside whatever its winding."""
    values = []
    for start, end in ((1, 2), (2, 0), (0, 1)):
        (ax, ay), (bx, by) = corners[start], corners[end]
        values.append((x - ax) * (by - ay) - (y - ay) * (bx - ax))
    values = np.array(values)
    (x0, y0), (x1, y1), (x2, y2) = corners
    return values * -np.sign((x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0))


def sphere(rows=40, cols=60, radius=0.09, centre=(0.0, 0.0, 0.6)):
    """UV sphere with outward front faces: vertices (n, 3), faces (m, 3), uv (n, 2)."""
    polar, azimuth = np.meshgrid(np.linspace(0, np.pi, rows), np.linspace(0, 2 * np.pi, cols, endpoint=False),
                                 indexing="ij")
    vertices = np.stack([np.sin(polar) * np.cos(azimuth), -np.cos(polar), np.sin(polar) * np.sin(azimuth)], -1)
    vertices = vertices.reshape(-1, 3) * radius + centre
    uv = np.stack([azimuth / (2 * np.pi), polar / np.pi], -1).reshape(-1, 2)
    ring = np.arange(cols)
    faces = []
    for row in range(rows - 1):
        a, b = row * cols + ring, row * cols + (ring + 1) % cols
        faces += [np.stack([a, a + cols, b], 1), np.stack([b, a + cols, b + cols], 1)]
    return vertices, np.concatenate(faces), uv


def test_default_camera_frames_a_face_at_60_cm_at_half_the_width():
    camera = Camera.default(640, 480)
    left, right = camera.project(np.array([[-0.08, 0.0, 0.6], [0.08, 0.0, 0.6]]))[:, 0]
    assert 0.45 <= (right - left) / 640 <= 0.55
    assert camera.project(np.array([[0.0, 0.0, 1.0]]))[0] == pytest.approx([319.5, 239.5])


def test_scaled_camera_keeps_pixel_centre_convention():
    camera = Camera.default(64, 48)
    points = np.array([[0.01, -0.02, 0.5], [-0.1, 0.05, 0.7]])
    assert camera.scaled(3).size == (192, 144)
    np.testing.assert_allclose(camera.scaled(3).project(points), 3 * camera.project(points) + 1, atol=1e-9)


@pytest.mark.parametrize("seed", range(6))
def test_triangle_covers_exactly_the_pixels_whose_centres_are_inside(seed):
    rng = np.random.default_rng(seed)
    camera = Camera.default(48, 40, fov_deg=40)
    vertices = np.column_stack([rng.uniform(-0.15, 0.15, (3, 2)), rng.uniform(0.4, 0.9, 3)])
    gbuffer = rasterize(camera, vertices, np.array([[0, 1, 2]]))
    x, y = pixel_centres(48, 40)
    edges = edge_values(camera.project(vertices), x, y)
    inside = (edges > 0).all(axis=0)
    undecided = (np.abs(edges) < 1e-9).any(axis=0)  # centres on an edge: the fill rule decides
    assert inside.sum() > 10
    np.testing.assert_array_equal((gbuffer.face_id == 0)[~undecided], inside[~undecided])


def test_mesh_with_shared_edges_covers_each_pixel_once():
    # A 5 x 5 grid of integer (pixel-centre) vertices, jittered by whole pixels, so many centres lie exactly on
    # edges and at vertices; both diagonals are used so shared edges run in all directions.
    rng = np.random.default_rng(1)
    grid = np.stack(np.meshgrid(np.arange(5) * 8.0, np.arange(5) * 8.0, indexing="xy"), -1).reshape(-1, 2)
    interior = (grid > 0).all(axis=1) & (grid < 32).all(axis=1)
    grid[interior] += rng.integers(-2, 3, (interior.sum(), 2))
    faces = []
    for row in range(4):
        for col in range(4):
            a, b, c, d = row * 5 + col, row * 5 + col + 1, row * 5 + col + 5, row * 5 + col + 6
            faces += [[a, c, b], [b, c, d]] if (row + col) % 2 else [[a, c, d], [a, d, b]]
    corners = grid[np.array(faces)]
    (x0, y0), (x1, y1), (x2, y2) = corners[:, 0].T, corners[:, 1].T, corners[:, 2].T
    assert ((x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0) < 0).all()  # jitter folded no triangle over
    camera, vertices = pixel_camera(33, 33), on_screen(grid)
    coverage = np.zeros((33, 33), dtype=int)
    for face in faces:
        coverage += rasterize(camera, vertices, np.array([face])).face_id >= 0
    # Only the square's own outer boundary is decided by the fill rule alone (right and bottom edges excluded).
    np.testing.assert_array_equal(coverage[:32, :32], 1)
    whole = rasterize(camera, vertices, np.array(faces))
    np.testing.assert_array_equal(whole.face_id[:32, :32] >= 0, True)


def test_zbuffer_keeps_the_nearer_of_two_overlapping_triangles():
    camera = pixel_camera(20, 20)
    near = on_screen([[2, 2], [2, 17], [17, 2]], depth=1.0)
    far = on_screen([[3, 3], [3, 18], [18, 3]], depth=2.0)
    for faces, near_id in ((np.array([[0, 1, 2], [3, 4, 5]]), 0), (np.array([[3, 4, 5], [0, 1, 2]]), 1)):
        gbuffer = rasterize(camera, np.vstack([near, far]), faces)
        assert gbuffer.face_id[5, 5] == near_id
        assert gbuffer.depth[5, 5] == pytest.approx(1.0)
        assert gbuffer.face_id[5, 1] == -1 and gbuffer.face_id[17, 3] == 1 - near_id  # far triangle only
        assert gbuffer.depth[17, 3] == pytest.approx(2.0)


def tilted_checkerboard(size_px=(96, 80), squares=8, texels_per_square=32):
    """A square plane turned 55 degrees about the vertical axis, uv spanning it, and a checker texture."""
    angle = np.radians(55)
    centre = np.array([0.0, 0.0, 1.0])
    u_axis = np.array([np.cos(angle), 0.0, np.sin(angle)])
    v_axis = np.array([0.0, 1.0, 0.0])
    side = 0.5
    uv = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    vertices = centre + side * ((uv[:, :1] - 0.5) * u_axis + (uv[:, 1:] - 0.5) * v_axis)
    faces = np.array([[0, 2, 1], [1, 2, 3]])
    cells = np.indices((squares * texels_per_square,) * 2) // texels_per_square
    texture = np.repeat(((cells[0] + cells[1]) % 2).astype(np.float32)[..., None], 3, axis=2)
    camera = Camera.default(*size_px, fov_deg=40)
    return camera, vertices, faces, uv, texture, (centre, u_axis, v_axis, side)


def analytic_uv(camera, plane):
    """Texture coordinates (H, W, 2) where each pixel centre's ray meets the plane."""
    centre, u_axis, v_axis, side = plane
    x, y = pixel_centres(*camera.size)
    rays = np.stack([x, y, np.ones_like(x)], -1) @ np.linalg.inv(camera.K).T
    normal = np.cross(u_axis, v_axis)
    points = rays * ((normal @ centre) / (rays @ normal))[..., None]
    return np.stack([(points - centre) @ u_axis / side + 0.5, (points - centre) @ v_axis / side + 0.5], -1)


def test_interpolation_is_perspective_correct_on_a_tilted_plane():
    camera, vertices, faces, uv, _, plane = tilted_checkerboard()
    gbuffer = rasterize(camera, vertices, faces)
    covered = gbuffer.face_id >= 0
    assert covered.mean() > 0.3
    np.testing.assert_allclose(interpolate(gbuffer, faces, uv)[covered], analytic_uv(camera, plane)[covered],
                               atol=1e-6)  # float32 weights
    depth = interpolate(gbuffer, faces, vertices)[..., 2]
    np.testing.assert_allclose(gbuffer.depth[covered], depth[covered], rtol=1e-6)


def test_checkerboard_grid_lines_render_where_the_projection_puts_them():
    squares = 8
    camera, vertices, faces, uv, texture, plane = tilted_checkerboard(squares=squares)
    image = render(camera, vertices, faces, uv, [0, 0], [texture], lights=[], ambient=1.0)
    expected_uv = analytic_uv(camera, plane)
    # Grid-line distance of each pixel centre in pixels, from the uv gradient of the true mapping.
    cell = expected_uv * squares
    line_distance = np.abs(cell - np.round(cell))
    gradient = np.hypot(*np.gradient(cell, axis=(1, 0)))  # (2, H, W): d cell / d pixel per uv axis
    distance_px = np.min(line_distance / np.maximum(gradient, 1e-12), axis=-1)
    inside = rasterize(camera, vertices, faces).face_id >= 0
    clear = inside & (distance_px > 0.6)
    expected = (np.floor(cell[..., 0]) + np.floor(cell[..., 1])) % 2 * 255
    assert clear.sum() > 1000
    np.testing.assert_array_equal(image[..., 0][clear], expected[clear])


def test_projected_point_lands_on_the_pixel_its_tiny_triangle_renders():
    camera = Camera.default(64, 48)
    rng = np.random.default_rng(3)
    angles = np.radians([90, 210, 330])
    offsets_px = 0.7 * np.column_stack([np.cos(angles), np.sin(angles)])  # covers a disc of radius 0.35 px
    for _ in range(20):
        pixel = np.array([rng.integers(5, 59), rng.integers(5, 43)])
        target = pixel + rng.uniform(-0.2, 0.2, 2)
        depth = rng.uniform(0.4, 1.0)
        point = np.linalg.inv(camera.K) @ np.append(target, 1.0) * depth
        np.testing.assert_allclose(camera.project(point[None])[0], target, atol=1e-9)
        vertices = point + np.column_stack([offsets_px * depth / camera.K[0, 0], np.zeros(3)])
        rows, cols = np.nonzero(rasterize(camera, vertices, [[0, 1, 2]]).face_id == 0)
        assert (list(cols), list(rows)) == ([pixel[0]], [pixel[1]])


@pytest.mark.parametrize("supersample", [1, 2])
def test_rendered_pixel_centres_are_projections_of_their_surface_points(supersample):
    camera = Camera.default(64, 48)
    vertices = np.array([[-0.08, -0.05, 0.5], [0.02, 0.09, 0.9], [0.1, -0.06, 0.7]])
    gbuffer = rasterize(camera, vertices, [[0, 1, 2]], supersample=supersample)
    rows, cols = np.nonzero(gbuffer.face_id == 0)
    assert len(rows) > 100 * supersample ** 2
    surface = interpolate(gbuffer, [[0, 1, 2]], vertices)[rows, cols]
    np.testing.assert_allclose(camera.scaled(supersample).project(surface), np.column_stack([cols, rows]),
                               atol=1e-4)  # float32 weights


def test_repeated_renders_are_byte_identical_across_thread_counts():
    vertices, faces, uv = sphere()
    rng = np.random.default_rng(0)
    textures = [rng.random((64, 64, 3), dtype=np.float32), rng.random((32, 16, 3), dtype=np.float32)]
    material_ids = np.arange(len(faces)) % 2
    camera = Camera.default(160, 120)
    first = render(camera, vertices, faces, uv, material_ids, textures, supersample=2)
    assert render(camera, vertices, faces, uv, material_ids, textures, supersample=2).tobytes() == first.tobytes()
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        single = render(camera, vertices, faces, uv, material_ids, textures, supersample=2)
    finally:
        numba.set_num_threads(threads)
    assert single.tobytes() == first.tobytes()


@pytest.mark.parametrize("supersample", [1, 3])
def test_background_is_kept_where_nothing_covers(supersample):
    vertices, faces, uv = sphere(radius=0.05)
    camera = Camera.default(80, 60)
    background = np.random.default_rng(2).random((60, 80, 3), dtype=np.float32)
    expected = np.floor(background.astype(np.float64) * 255 + 0.5)
    image = render(camera, vertices, faces, uv, np.zeros(len(faces)), [WHITE], supersample=supersample,
                   background=background)
    coverage = rasterize(camera, vertices, faces, supersample=supersample).face_id >= 0
    untouched = ~coverage.reshape(60, supersample, 80, supersample).any(axis=(1, 3))
    assert 0.3 < untouched.mean() < 0.95
    np.testing.assert_array_equal(image[untouched], expected[untouched])
    black = render(camera, vertices, faces, uv, np.zeros(len(faces)), [WHITE], supersample=supersample)
    assert (black[untouched] == 0).all()


def test_supersampling_blends_edges_by_covered_area():
    # A white half-plane whose edge runs vertically through the middle of pixel column 10.
    camera = pixel_camera(20, 4)
    vertices = on_screen([[10.0, -1.0], [10.0, 10.0], [30.0, -1.0]])
    image = render(camera, vertices, [[0, 1, 2]], np.zeros((3, 2)), [0], [WHITE], lights=[], ambient=1.0,
                   supersample=4)
    np.testing.assert_array_equal(image[:, :10], 0)
    np.testing.assert_array_equal(image[:, 10], 128)  # 2 of 4 sub-pixel columns covered
    np.testing.assert_array_equal(image[:, 11:], 255)


def test_lambert_and_blinn_phong_follow_the_light_angle():
    camera = pixel_camera(8, 8)
    vertices = on_screen([[-1, -1], [-1, 20], [20, -1]])  # faces the camera, normal (0, 0, -1)
    normals = np.tile([0.0, 0.0, -1.0], (3, 1))
    gbuffer = rasterize(camera, vertices, [[0, 1, 2]])
    grey = np.full((1, 1, 3), 0.5, dtype=np.float32)

    def shaded(direction, specular=0.0):
        image = shade(gbuffer, vertices, [[0, 1, 2]], np.zeros((3, 2)), normals, [0], [grey],
                      lights=[DirectionalLight(direction, (1.0, 0.5, 0.25))], ambient=0.2, specular=specular,
                      shininess=8.0)
        return image[0, 0]  # pixel (0, 0) looks straight down the optical axis

    light = np.array([1.0, 0.5, 0.25])
    head_on = 0.5 * (0.2 + light)
    at_60_deg = 0.5 * (0.2 + 0.5 * light)
    highlight = 0.4 * np.cos(np.radians(30)) ** 8 * light  # half-vector halfway between light and view
    for direction, specular, expected in (((0, 0, -1), 0.0, head_on), ((np.sqrt(3), 0, -1), 0.0, at_60_deg),
                                          ((1, 0, 1), 0.0, 0.5 * 0.2 * np.ones(3)),  # light behind: ambient
                                          ((np.sqrt(3), 0, -1), 0.4, at_60_deg + highlight)):
        np.testing.assert_allclose(shaded(direction, specular).astype(float), expected * 255, atol=0.51)


def test_texture_row_zero_is_v_zero_and_materials_pick_their_texture():
    camera = pixel_camera(16, 16)
    vertices = on_screen([[-0.5, -0.5], [15.5, -0.5], [-0.5, 15.5], [15.5, 15.5]])
    uv = (vertices[:, :2] + 0.5) / 16  # the image maps onto the texture one to one
    faces = np.array([[0, 2, 1], [1, 2, 3]])
    top_red = np.zeros((16, 16, 3), dtype=np.float32)
    top_red[:8, :, 2] = 1.0
    left_green = np.zeros((16, 16, 3), dtype=np.float32)
    left_green[:, :8, 1] = 1.0
    image = render(camera, vertices, faces, uv, [0, 0], [top_red], lights=[], ambient=1.0)
    np.testing.assert_array_equal(image, np.round(top_red * 255))  # texel centres sit on pixel centres
    image = render(camera, vertices, faces, uv, [0, 1], [top_red, left_green], lights=[], ambient=1.0)
    assert tuple(image[2, 10]) == (0, 0, 255)  # upper-left triangle: first texture
    assert tuple(image[14, 3]) == (0, 255, 0)  # lower-right triangle: second texture


def test_backface_culling_is_optional():
    camera = pixel_camera(10, 10)
    clockwise = on_screen([[1, 1], [8, 1], [1, 8]])  # clockwise on screen: seen from behind
    faces = np.array([[0, 1, 2]])
    assert (rasterize(camera, clockwise, faces).face_id == 0).sum() > 20
    assert (rasterize(camera, clockwise, faces, cull_backfaces=True).face_id == -1).all()
    assert (rasterize(camera, clockwise, faces[:, ::-1], cull_backfaces=True).face_id == 0).sum() > 20


def test_vertex_normals_of_a_sphere_point_outward_and_toward_the_camera_on_front_faces():
    vertices, faces, _ = sphere(centre=(0.0, 0.0, 0.0))
    normals = vertex_normals(vertices, faces)
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0)
    assert (np.sum(normals * vertices / 0.09, axis=1) > 0.99).all()
    corner = vertex_normals(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]]), [[0, 1, 2], [0, 2, 3]])[0]
    np.testing.assert_allclose(corner, [0.5 ** 0.5, 0, 0.5 ** 0.5])  # equal areas, equal weights


def test_bad_materials_raise_input_error():
    camera = pixel_camera(4, 4)
    vertices = on_screen([[0, 0], [0, 3], [3, 0]])
    with pytest.raises(InputError, match="textures"):
        render(camera, vertices, [[0, 1, 2]], np.zeros((3, 2)), [1], [WHITE])
    with pytest.raises(InputError, match="shininess"):
        render(camera, vertices, [[0, 1, 2]], np.zeros((3, 2)), [0], [WHITE], shininess=-1.0)
