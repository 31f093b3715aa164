"""The procedural face rig of the demo studio: one mesh, ARKit-named expression shapes, features, regions.

The skin is a blue-noise Delaunay triangulation of the face's rest plane, lifted to depth by
:meth:`Layout.depth`, with real holes where the lips part and the eyes open. Behind the holes sit a mouth
cavity, upper and lower teeth, a tongue and two eyeballs, all parts of the same mesh so every expression
shares one connectivity. Lengths are centimetres in the rig frame (x to the subject's left, y up, z out).

Why one module: every part (skin, eyeballs, teeth, tongue, cavity, inner lip) is built in one pass against one
layout and one vertex numbering, and the expression shapes index those parts directly.
"""
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numba import njit
from scipy.spatial import Delaunay

from talkmesh.core.features import FEATURE_NAMES
from talkmesh.studio.layout import Identity, Layout, smoothstep

PARTS = ("skin", "eyeball", "upper_teeth", "lower_teeth", "tongue", "cavity", "inner_lip")
SKIN, EYEBALL, UPPER_TEETH, LOWER_TEETH, TONGUE, CAVITY, INNER_LIP = range(len(PARTS))


@dataclass
class Rig:
    """A face rig: the neutral mesh, expression offsets and everything a renderer and the truth need.

    Attributes
    ----------
    neutral : (n, 3) float64
        Rest vertices, centimetres, rig frame.
    faces : (m, 3) int32
        Triangles, counter-clockwise seen from the front (+z).
    shapes : dict of str to (n, 3) float64
        Per-expression vertex offsets from neutral at full weight, named as ARKit blendshapes.
    uv : (n, 2) float64
        Texture coordinates into the texture of each vertex's part (v = 0 at the texture's top row).
    part : (n,) int8
        Which of :data:`PARTS` each vertex belongs to; ``face_part`` (m,) likewise per triangle.
    textures : list of (h, w, 3) float32
        BGR textures in [0, 1], indexed by part.
    feature_vertices : (48,) int64
        Vertex ids of the 48 feature points, in :data:`talkmesh.core.features.FEATURE_NAMES` order.
    regions : dict of str to (k,) int64
        Vertex ids of ``lips``, ``left_eye``, ``right_eye``, ``mouth`` and ``face``.
    face_plane : (2, 3) float64
        A point on and the unit normal of the plane that best fits the rigid part of the face.
    """

    neutral: np.ndarray
    faces: np.ndarray
    shapes: dict
    uv: np.ndarray
    part: np.ndarray
    face_part: np.ndarray
    textures: list
    feature_vertices: np.ndarray
    regions: dict
    face_plane: np.ndarray
    identity: Identity = field(repr=False, default=None)

    @property
    def shape_names(self):
        return list(self.shapes)

    @cached_property
    def offset_matrix(self):
        """All expression offsets as one (k, n * 3) float64 matrix, in :attr:`shape_names` order."""
        return np.stack(list(self.shapes.values())).reshape(len(self.shapes), -1)

    def pose(self, weights):
        """Vertices for blend weights.

        Parameters
        ----------
        weights : (k,) float or dict of str to float
            Weights in :attr:`shape_names` order, or by name.

        Returns
        -------
        (n, 3) float64
        """
        if isinstance(weights, dict):
            weights = [weights.get(name, 0.0) for name in self.shapes]
        return self.pose_sequence(np.asarray(weights, dtype=np.float64)[None])[0]

    def pose_sequence(self, weights):
        """Vertices for a sequence of blend weights. (T, k) -> (T, n, 3) float64."""
        flat = self.neutral.reshape(1, -1) + np.asarray(weights, dtype=np.float64) @ self.offset_matrix
        return flat.reshape(len(weights), -1, 3)


    def save(self, path):
        """Everything but the identity as one .npz, so later jobs need not rebuild or reload the rig."""
        from talkmesh.io.records import write_npz

        arrays = {"neutral": self.neutral, "faces": self.faces, "shape_names": np.array(self.shape_names),
                  "shape_offsets": np.stack(list(self.shapes.values())), "uv": self.uv, "part": self.part,
                  "face_part": self.face_part, "feature_vertices": self.feature_vertices,
                  "face_plane": self.face_plane, "region_names": np.array(list(self.regions)),
                  "texture_count": np.int64(len(self.textures))}
        arrays.update({f"region_{name}": ids for name, ids in self.regions.items()})
        arrays.update({f"texture_{index}": texture for index, texture in enumerate(self.textures)})
        write_npz(path, arrays)


def load_rig(path):
    """A rig written by :meth:`Rig.save`."""
    with np.load(path) as data:
        return Rig(neutral=data["neutral"], faces=data["faces"],
                   shapes=dict(zip(data["shape_names"].tolist(), data["shape_offsets"])), uv=data["uv"],
                   part=data["part"], face_part=data["face_part"],
                   textures=[data[f"texture_{index}"] for index in range(int(data["texture_count"]))],
                   feature_vertices=data["feature_vertices"],
                   regions={name: data[f"region_{name}"] for name in data["region_names"].tolist()},
                   face_plane=data["face_plane"])


# --- meshing ------------------------------------------------------------------------------------------

@njit(cache=True)
def _accept_blue_noise(fixed, candidates, radii, cell):
    """Greedy Poisson-disc selection: keep each candidate that has no kept point nearer than its radius."""
    origin_x = min(fixed[:, 0].min(), candidates[:, 0].min()) - 1.0
    origin_y = min(fixed[:, 1].min(), candidates[:, 1].min()) - 1.0
    width = int((max(fixed[:, 0].max(), candidates[:, 0].max()) - origin_x) / cell) + 3
    height = int((max(fixed[:, 1].max(), candidates[:, 1].max()) - origin_y) / cell) + 3
    capacity = 8
    grid = -np.ones((height, width, capacity), dtype=np.int64)
    counts = np.zeros((height, width), dtype=np.int64)
    points = np.empty((len(fixed) + len(candidates), 2))
    total = 0
    for index in range(len(fixed)):
        points[total] = fixed[index]
        gx = int((fixed[index, 0] - origin_x) / cell)
        gy = int((fixed[index, 1] - origin_y) / cell)
        if counts[gy, gx] < capacity:
            grid[gy, gx, counts[gy, gx]] = total
            counts[gy, gx] += 1
        total += 1
    accepted = np.zeros(len(candidates), dtype=np.bool_)
    for index in range(len(candidates)):
        x, y, radius = candidates[index, 0], candidates[index, 1], radii[index]
        gx = int((x - origin_x) / cell)
        gy = int((y - origin_y) / cell)
        reach = int(np.ceil(radius / cell))
        free = True
        for cy in range(max(gy - reach, 0), min(gy + reach + 1, height)):
            for cx in range(max(gx - reach, 0), min(gx + reach + 1, width)):
                for slot in range(counts[cy, cx]):
                    other = grid[cy, cx, slot]
                    if (points[other, 0] - x) ** 2 + (points[other, 1] - y) ** 2 < radius * radius:
                        free = False
                        break
                if not free:
                    break
            if not free:
                break
        if free and counts[gy, gx] < capacity:
            accepted[index] = True
            points[total, 0], points[total, 1] = x, y
            grid[gy, gx, counts[gy, gx]] = total
            counts[gy, gx] += 1
            total += 1
    return accepted


def _inside_polygon(points, polygon):
    """Even-odd point-in-polygon test. points (n, 2), polygon (k, 2) -> (n,) bool."""
    x, y = points[:, 0:1], points[:, 1:2]
    x0, y0 = polygon[:, 0], polygon[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    crosses = (y0 > y) != (y1 > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
    return (crosses & (x < x_cross)).sum(axis=1) % 2 == 1


def _spacing(layout, points):
    """Target vertex spacing (cm): fine on the lips and lids, coarse on forehead and cheeks."""
    i = layout.identity
    x, y = points[:, 0], points[:, 1]
    near_mouth = ((x / (i.mouth_half_width + 1.2)) ** 2 + ((y - i.mouth_y) / 1.9) ** 2)
    near_eyes = np.minimum(((x - i.eye_x) / 2.0) ** 2 + ((y - i.eye_y) / 1.3) ** 2,
                           ((x + i.eye_x) / 2.0) ** 2 + ((y - i.eye_y) / 1.3) ** 2)
    detail = np.maximum(smoothstep(1.6, 0.9, near_mouth), smoothstep(1.6, 0.9, near_eyes))
    return 0.3 - (0.3 - 0.15) * detail


def _chain(points):
    return np.asarray(points, dtype=np.float64).reshape(-1, 2)


class _SkinBuilder:
    """Lays out the skin's constrained vertices (contours and feature anchors), fills the rest, triangulates."""

    mouth_samples = 33  # per inner lip contour, corners included; 4k + 1 so t = 0, +-0.5 are samples
    lid_samples = 17  # per eyelid, corners included

    def __init__(self, layout, rng):
        self.layout = layout
        self.rng = rng
        self.points = []  # fixed points, in insertion order
        self.tags = {}  # name -> index into fixed points

    def add(self, point, tag=None):
        self.points.append(np.asarray(point, dtype=np.float64))
        if tag is not None:
            self.tags[tag] = len(self.points) - 1
        return len(self.points) - 1

    def add_contours(self):
        layout, i = self.layout, self.layout.identity
        t = np.linspace(-1.0, 1.0, self.mouth_samples)
        upper, lower = layout.inner_lip(t, True), layout.inner_lip(t, False)
        self.upper_lip_chain = [self.add(p) for p in upper]
        self.lower_lip_chain = [self.upper_lip_chain[0]] + [self.add(p) for p in lower[1:-1]] + [self.upper_lip_chain[-1]]
        self.mouth_hole = np.concatenate([upper, lower[-2:0:-1]])
        self.lid_chains, self.eye_holes = [], []
        for side in (0, 1):
            t = np.linspace(-1.0, 1.0, self.lid_samples)
            upper, lower = layout.lid(side, t, True), layout.lid(side, t, False)
            upper_ids = [self.add(p) for p in upper]
            lower_ids = [upper_ids[0]] + [self.add(p) for p in lower[1:-1]] + [upper_ids[-1]]
            self.lid_chains.append((upper_ids, lower_ids))
            self.eye_holes.append(np.concatenate([upper, lower[-2:0:-1]]))
        perimeter = np.pi * (i.face_half_width + i.face_half_height)
        angles = np.linspace(0.0, 2 * np.pi, int(perimeter / 0.34), endpoint=False)
        self.outline = layout.outline(angles)
        self.outline_ids = [self.add(p) for p in self.outline]

    def add_feature_anchors(self):
        """Put a vertex exactly where each feature point that is not on a contour lies."""
        layout, i = self.layout, self.layout.identity
        mid = self.mouth_samples // 2
        quarter = mid // 2
        right_eye, left_eye = self.lid_chains[1], self.lid_chains[0]  # side 1 has x < 0: subject's right
        centre = self.lid_samples // 2
        ids = {
            # the right eye's t = -1 end is its outer corner (x < 0); the left eye's t = +1 end is its outer one
            "right_eye_outer": right_eye[0][0], "right_eye_top": right_eye[0][centre],
            "right_eye_inner": right_eye[0][-1], "right_eye_bottom": right_eye[1][centre],
            "left_eye_inner": left_eye[0][0], "left_eye_top": left_eye[0][centre],
            "left_eye_outer": left_eye[0][-1], "left_eye_bottom": left_eye[1][centre],
            "lip_inner_right_corner": self.upper_lip_chain[0],
            "lip_inner_upper_1": self.upper_lip_chain[mid - quarter],
            "lip_inner_upper_middle": self.upper_lip_chain[mid],
            "lip_inner_upper_3": self.upper_lip_chain[mid + quarter],
            "lip_inner_left_corner": self.upper_lip_chain[-1],
            "lip_inner_lower_3": self.lower_lip_chain[mid + quarter],
            "lip_inner_lower_middle": self.lower_lip_chain[mid],
            "lip_inner_lower_1": self.lower_lip_chain[mid - quarter],
        }
        for side, prefix in ((1, "right"), (0, "left")):
            names = [f"{prefix}_brow_inner", f"{prefix}_brow_middle", f"{prefix}_brow_outer"]
            for t, name in zip((0.0, 0.5, 1.0), names):
                ids[name] = self.add(layout.brow(side, np.array(t)))
        tip = i.nose_tip_y
        ids["nose_bridge"] = self.add((0.0, i.eye_y - 0.1))
        ids["nose_tip"] = self.add((0.0, tip))
        ids["nose_right_wing"] = self.add((-1.05, tip + 0.1))
        ids["nose_left_wing"] = self.add((1.05, tip + 0.1))
        outer_t = {"upper": (-0.6, -0.25, 0.0, 0.25, 0.6), "lower": (0.6, 0.3, 0.0, -0.3, -0.6)}
        ids["lip_outer_right_corner"] = self.add(layout.outer_lip(np.array(-1.0), True))
        for number, t in zip((1, 2, "middle", 4, 5), outer_t["upper"]):
            ids[f"lip_outer_upper_{number}"] = self.add(layout.outer_lip(np.array(t), True))
        ids["lip_outer_left_corner"] = self.add(layout.outer_lip(np.array(1.0), True))
        for number, t in zip((5, 4, "middle", 2, 1), outer_t["lower"]):
            ids[f"lip_outer_lower_{number}"] = self.add(layout.outer_lip(np.array(t), False))
        chin, mouth = i.chin_y, i.mouth_y
        lower_lip_bottom = layout.outer_lip(np.array(0.0), False)[1]
        jaw = {"right_cheek": (-6.2, i.eye_y - 2.2), "right_jaw_upper": (-5.8, mouth + 0.6),
               "right_jaw": (-4.6, chin + 2.3), "right_chin": (-2.5, chin + 0.55), "chin": (0.0, chin),
               "left_chin": (2.5, chin + 0.55), "left_jaw": (4.6, chin + 2.3), "left_jaw_upper": (5.8, mouth + 0.6),
               "left_cheek": (6.2, i.eye_y - 2.2), "below_lower_lip": (0.0, 0.5 * (lower_lip_bottom + chin))}
        for name, point in jaw.items():
            ids[name] = self.add(point)
        self.feature_ids = [ids[name] for name in FEATURE_NAMES]

    def fill_and_triangulate(self):
        layout = self.layout
        fixed = np.array(self.points)
        step = 0.06
        xs = np.arange(-9.0, 9.0, step)
        ys = np.arange(-11.0, 12.5, step)
        grid = np.stack(np.meshgrid(xs, ys), -1).reshape(-1, 2)
        grid += self.rng.uniform(-0.5 * step, 0.5 * step, grid.shape)
        keep = layout.inside_outline(grid[:, 0], grid[:, 1], margin=0.12)
        for hole in [self.mouth_hole] + self.eye_holes:
            keep &= ~_inside_polygon(grid, hole)
        candidates = grid[keep][self.rng.permutation(int(keep.sum()))]
        radii = _spacing(layout, candidates)
        # fixed points keep free space around them too: a candidate must be a radius away from them
        accepted = _accept_blue_noise(fixed, candidates, radii, 0.16)
        rest = np.concatenate([fixed, candidates[accepted]])
        triangles = Delaunay(rest).simplices
        centroids = rest[triangles].mean(axis=1)
        keep = layout.inside_outline(centroids[:, 0], centroids[:, 1], margin=-0.01)
        for hole in [self.mouth_hole] + self.eye_holes:
            keep &= ~_inside_polygon(centroids, hole)
        triangles = triangles[keep]
        a, b, c = rest[triangles[:, 0]], rest[triangles[:, 1]], rest[triangles[:, 2]]
        cross = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
        triangles[cross < 0] = triangles[cross < 0][:, [0, 2, 1]]  # counter-clockwise seen from +z
        return rest, triangles.astype(np.int32)


# --- the parts behind the skin -------------------------------------------------------------------------

def _inner_lips(builder, skin, offset):
    """Strips that roll each lip edge back into the mouth, so the slit shows lip, not what lies behind.

    Returns the strip vertices (k, 3), their triangles (indices counted from ``offset``, chain vertices
    referring into the skin), and for each strip vertex the skin vertex it moves with.
    """
    vertices, faces, anchors = [], [], []
    for chain, toward_slit in ((builder.upper_lip_chain, -1.0), (builder.lower_lip_chain, 1.0)):
        interior = chain[1:-1]
        rows = []
        for depth, drop in ((0.22, 0.012), (0.5, 0.02)):
            start = offset + len(vertices)
            for vertex in interior:
                vertices.append(skin[vertex] + (0.0, toward_slit * drop, -depth))
                anchors.append(vertex)
            rows.append(list(range(start, start + len(interior))))
        edge, first, second = list(chain), [chain[0]] + rows[0] + [chain[-1]], rows[1]
        for k in range(len(edge) - 1):
            if 0 < k < len(edge) - 2:
                faces += [(edge[k], edge[k + 1], first[k + 1]), (edge[k], first[k + 1], first[k])]
            elif k == 0:
                faces.append((edge[0], edge[1], first[1]))
            else:
                faces.append((edge[k], edge[k + 1], first[k]))
        for k in range(len(second) - 1):
            faces += [(first[k + 1], first[k + 2], second[k + 1]), (first[k + 1], second[k + 1], second[k])]
    vertices = np.array(vertices)
    faces = np.array(faces)
    everything = np.concatenate([skin, vertices])
    a, b, c = everything[faces[:, 0]], everything[faces[:, 1]], everything[faces[:, 2]]
    facing = np.cross(b - a, c - a)[:, 2] < 0
    faces[facing] = faces[facing][:, [0, 2, 1]]
    return vertices, faces, np.array(anchors)


def _grid_faces(rows, columns, offset):
    """Triangles of a (rows, columns) vertex grid, counter-clockwise when rows go down and columns right."""
    r, c = np.meshgrid(np.arange(rows - 1), np.arange(columns - 1), indexing="ij")
    top_left = (r * columns + c).ravel() + offset
    top_right, bottom_left = top_left + 1, top_left + columns
    bottom_right = bottom_left + 1
    return np.concatenate([np.stack([top_left, bottom_left, top_right], 1),
                           np.stack([top_right, bottom_left, bottom_right], 1)])


def _eyeball(centre, radius, rows=14, columns=28):
    """Front cap of a sphere (out to 105 degrees from +z): vertices (k, 3), faces, uv around the pupil."""
    polar = np.radians(np.linspace(0.0, 105.0, rows))
    azimuth = np.linspace(0.0, 2 * np.pi, columns, endpoint=False)
    p, a = np.meshgrid(polar, azimuth, indexing="ij")
    direction = np.stack([np.sin(p) * np.cos(a), np.sin(p) * np.sin(a), np.cos(p)], -1).reshape(-1, 3)
    vertices = centre + radius * direction
    uv = 0.5 + 0.5 * direction[:, :2] * np.array([1.0, -1.0]) / np.sin(np.radians(105.0))
    faces = []
    for row in range(rows - 1):
        for column in range(columns):
            a0, a1 = row * columns + column, row * columns + (column + 1) % columns
            b0, b1 = a0 + columns, a1 + columns
            if row > 0:
                faces.append((a0, b0, a1))
            faces.append((a1, b0, b1))
    faces = np.array(faces)
    # drop the pole row's duplicate vertices by merging them onto the first
    first = np.arange(len(vertices))
    first[:columns] = 0
    return vertices, first[faces], uv


def _arch(layout, top, bottom, depth_back, rows, columns, half_width):
    """A curved band (teeth or gums) following the dental arch behind the lips. Returns vertices, uv."""
    i = layout.identity
    x = np.linspace(-half_width, half_width, columns)
    y = np.linspace(top, bottom, rows)
    xx, yy = np.meshgrid(x, y)
    lip_front = layout.base_depth(0.0, i.mouth_y)
    zz = lip_front - depth_back - 0.5 * (xx / half_width) ** 2 * half_width * 0.45
    uv = np.stack([(xx + half_width) / (2 * half_width), (yy - top) / (bottom - top)], -1)
    return np.stack([xx, yy, zz], -1).reshape(-1, 3), uv.reshape(-1, 2)


def _cup(layout, centre_depth_back, half_width, half_height, depth, rows=12, columns=20):
    """The mouth cavity: the back half of an ellipsoid, open towards the lips."""
    i = layout.identity
    lip_front = layout.base_depth(0.0, i.mouth_y)
    # t goes once round the rim, p from the rim (0) to the back of the cup (pi / 2)
    t, p = np.meshgrid(np.linspace(0.0, 2 * np.pi, columns), np.linspace(0.0, 0.5 * np.pi, rows))
    x = half_width * np.cos(t) * np.cos(p)
    y = i.mouth_y + half_height * np.sin(t) * np.cos(p)
    # the rim stays under the skin all round, so the cup never shows through the cheeks or the chin
    z = np.minimum(lip_front - centre_depth_back - depth * np.sin(p), layout.depth(x, y) - 0.45)
    uv = np.stack([t / (2 * np.pi), p / (0.5 * np.pi)], -1)
    return np.stack([x, y, z], -1).reshape(-1, 3), uv.reshape(-1, 2)


# --- expression shapes -----------------------------------------------------------------------------------

class _ShapeMaker:
    """Builds each ARKit-named offset field from the rest geometry."""

    jaw_open_deg = 13.0

    def __init__(self, layout, rest, part, lip_side, lid_side):
        self.layout = layout
        self.i = layout.identity
        self.rest = rest
        self.part = part
        self.skin = part == SKIN
        self.x, self.y = rest[:, 0], rest[:, 1]
        self.lip_side = lip_side  # +1 upper lip chain, -1 lower, 0 elsewhere (decided by position)
        self.lid_side = lid_side

    # weights ---------------------------------------------------------------------------------------
    def lower_side(self):
        """1 for what moves with the lower lip and jaw, 0 for what stays with the upper lip; blends beyond the corners."""
        i = self.i
        d = self.y - self.layout.slit_y(np.clip(self.x, -i.mouth_half_width, i.mouth_half_width))
        band = 0.04 + 0.55 * np.maximum(np.abs(self.x) - i.mouth_half_width, 0.0)
        side = 1.0 - smoothstep(-band, band, d)
        side = np.where(self.lip_side > 0, 0.0, np.where(self.lip_side < 0, 1.0, side))
        return side

    def jaw_weight(self):
        i = self.i
        below = 1.0 - smoothstep(i.mouth_y - 0.3, i.eye_y - 0.8, self.y)
        weight = self.lower_side() * below
        weight = np.where((self.part == TONGUE) | (self.part == LOWER_TEETH), 1.0, weight)
        weight = np.where(self.part == UPPER_TEETH, 0.0, weight)
        weight = np.where(self.part == CAVITY, smoothstep(0.4, -0.4, self.y - i.mouth_y), weight)
        weight = np.where(self.part == EYEBALL, 0.0, weight)
        return weight

    def lateral(self, reach=1.4):
        """1 across the mouth, fading to 0 at ``reach`` mouth half-widths from the centre."""
        return smoothstep(reach, 0.95, np.abs(self.x) / (self.i.mouth_half_width + 0.14))

    def lip(self, upper, reach=2.4):
        """1 on the upper (or lower) lip, fading over ``reach`` lip heights beyond its border; skin only."""
        distance = self.layout.lip_distance(self.x, self.y)
        side = 1.0 - self.lower_side() if upper else self.lower_side()
        along = smoothstep(reach, 1.0, distance) if upper else smoothstep(-reach, -1.0, distance)
        return side * along * self.lateral() * self.skin

    def opening_profile(self):
        """0 at the mouth corners, 1 in the middle: shapes that part the lips leave the corners in place."""
        t = np.clip(self.x / self.i.mouth_half_width, -1.0, 1.0)
        return np.clip(1.0 - t * t, 0.0, 1.0) ** 0.7

    def half(self, left):
        """Smooth split of the face into the subject's left (x > 0) and right halves; the halves sum to 1."""
        left_weight = smoothstep(-0.9, 0.9, self.x)
        return left_weight if left else 1.0 - left_weight

    def around(self, centre, radius):
        return np.exp(-((self.x - centre[0]) ** 2 + (self.y - centre[1]) ** 2) / radius ** 2) * self.skin

    def slide(self, dx, dy, dz_extra=0.0):
        """Offset that moves skin vertices in the rest plane and keeps them on the skin surface."""
        x, y = self.x + dx, self.y + dy
        offset = np.stack([dx, dy, self.layout.depth(x, y) - self.layout.depth(self.x, self.y) + dz_extra], -1)
        return offset * self.skin[:, None]

    @staticmethod
    def move(weight, vector):
        return weight[:, None] * np.asarray(vector, dtype=np.float64)[None, :]

    # shapes ----------------------------------------------------------------------------------------------
    def jaw_rotation(self):
        i = self.i
        hinge = np.array([i.eye_y - 1.6, -5.0])  # (y, z) of the jaw hinge, in front of the ears
        angle = np.radians(self.jaw_open_deg)
        y, z = self.y - hinge[0], self.rest[:, 2] - hinge[1]
        rotated_y = y * np.cos(angle) - z * np.sin(angle)
        rotated_z = z * np.cos(angle) + y * np.sin(angle)
        full = np.stack([np.zeros_like(y), rotated_y - y, rotated_z - z], -1)
        return full * self.jaw_weight()[:, None]

    def corner(self, left):
        return np.array([self.i.mouth_half_width * (1 if left else -1), self.layout.slit_y(self.i.mouth_half_width)])

    def lid_offsets(self, side, upper_target, lower_target):
        """Slide the lids so the upper edge moves by ``upper_target(t)`` and the lower by ``lower_target(t)`` (cm)."""
        i = self.i
        cx, cy = self.layout.eye_centres[side]
        t = np.clip((self.x - cx) / i.eye_half_width, -1.0, 1.0)
        upper_edge = self.layout.lid(side, t, True)[:, 1]
        lower_edge = self.layout.lid(side, t, False)[:, 1]
        middle = 0.5 * (upper_edge + lower_edge)
        is_upper = np.where(self.lid_side[side] > 0, True, np.where(self.lid_side[side] < 0, False, self.y > middle))
        lateral = smoothstep(1.5, 1.0, np.abs(self.x - cx) / i.eye_half_width)
        up_fall = smoothstep(1.5, 0.0, self.y - upper_edge)
        down_fall = smoothstep(1.0, 0.0, lower_edge - self.y)
        dy = np.where(is_upper, upper_target(t) * up_fall, lower_target(t) * down_fall) * lateral
        return self.slide(np.zeros_like(dy), dy)

    def make(self):
        i, layout = self.i, self.layout
        shapes = {}
        jaw = self.jaw_rotation()
        shapes["jawOpen"] = jaw
        jaw_weight = self.jaw_weight()
        shapes["jawForward"] = self.move(jaw_weight, (0.0, 0.0, 0.45))
        shapes["jawLeft"] = self.move(jaw_weight, (0.55, 0.0, 0.0))
        shapes["jawRight"] = self.move(jaw_weight, (-0.55, 0.0, 0.0))
        upper, lower = self.lip(True), self.lip(False)
        profile = self.opening_profile()
        close = -jaw * (lower * (self.skin > 0))[:, None]
        close += self.move(upper * profile, (0.0, -0.03, 0.0))
        shapes["mouthClose"] = close
        lips = np.maximum(upper, lower)
        narrow = -0.16 * self.x / i.mouth_half_width
        shapes["mouthFunnel"] = (np.stack([narrow * lips, 0.32 * upper * profile - 0.36 * lower * profile,
                                           0.55 * lips], -1))
        shapes["mouthPucker"] = np.stack([-0.42 * self.x / i.mouth_half_width * lips,
                                          -0.02 * upper * profile + 0.02 * lower * profile, 0.85 * lips], -1)
        mouth_area = np.maximum(lips, self.around((0.0, i.mouth_y), 2.2))
        shapes["mouthLeft"] = self.move(mouth_area, (0.5, 0.0, 0.0))
        shapes["mouthRight"] = self.move(mouth_area, (-0.5, 0.0, 0.0))
        for left, suffix in ((True, "L"), (False, "R")):
            sign = 1.0 if left else -1.0
            corner = self.around(self.corner(left), 1.35)
            half_lips = lips * self.half(left)
            shapes[f"mouthSmile_{suffix}"] = self.move(corner, (0.42 * sign, 0.42, -0.22))
            shapes[f"mouthFrown_{suffix}"] = self.move(corner, (0.05 * sign, -0.4, 0.0))
            shapes[f"mouthDimple_{suffix}"] = self.move(self.around(self.corner(left), 0.9), (0.22 * sign, 0.05, -0.3))
            shapes[f"mouthStretch_{suffix}"] = (self.move(corner, (0.5 * sign, -0.18, -0.1))
                                                + self.move(lower * profile * self.half(left), (0.0, -0.2, 0.0)))
            shapes[f"mouthPress_{suffix}"] = (self.move(upper * profile * self.half(left), (0.0, -0.03, -0.08))
                                              + self.move(lower * profile * self.half(left), (0.0, 0.03, -0.08))
                                              + self.move(half_lips * (1.0 - np.abs(layout.lip_distance(self.x, self.y)).clip(0, 1)),
                                                          (0.0, 0.0, -0.05)))
            shapes[f"mouthLowerDown_{suffix}"] = self.move(lower * profile * self.half(left), (0.0, -0.42, 0.05))
            shapes[f"mouthUpperUp_{suffix}"] = self.move(upper * profile * self.half(left), (0.0, 0.36, 0.05))
        roll_lower = lower * smoothstep(-1.6, -0.3, layout.lip_distance(self.x, self.y))
        roll_upper = upper * smoothstep(1.6, 0.3, layout.lip_distance(self.x, self.y))
        shapes["mouthRollLower"] = self.move(roll_lower * profile, (0.0, 0.22, -0.45))
        shapes["mouthRollUpper"] = self.move(roll_upper * profile, (0.0, -0.16, -0.4))
        chin = self.around((0.0, i.chin_y + 1.4), 2.0) * self.lower_side()
        shapes["mouthShrugLower"] = self.move(np.maximum(lower * profile * 0.8, chin), (0.0, 0.22, 0.3))
        shapes["mouthShrugUpper"] = self.move(upper * profile, (0.0, 0.18, 0.18))
        for side, suffix in ((0, "L"), (1, "R")):
            sign = 1.0 if side == 0 else -1.0
            close_upper = lambda t, side=side: self.layout.closed_lid_y(side, t) - self.layout.lid(side, t, True)[..., 1]
            close_lower = lambda t, side=side: self.layout.closed_lid_y(side, t) - self.layout.lid(side, t, False)[..., 1]
            shapes[f"eyeBlink_{suffix}"] = self.lid_offsets(side, close_upper, close_lower)
            shapes[f"eyeWide_{suffix}"] = self.lid_offsets(side, lambda t: 0.2 * (1 - t * t), lambda t: -0.05 * (1 - t * t))
            squint = self.lid_offsets(side, lambda t: -0.08 * (1 - t * t), lambda t: 0.16 * (1 - t * t))
            cheek_centre = (sign * (i.eye_x + 0.4), i.eye_y - 2.0)
            shapes[f"eyeSquint_{suffix}"] = squint + self.slide(0.0 * self.x, 0.18 * self.around(cheek_centre, 1.3))
            brow_points = layout.brow(side, np.linspace(0.0, 1.0, 7))
            distance = np.min(np.hypot(self.x[:, None] - brow_points[None, :, 0], self.y[:, None] - brow_points[None, :, 1]), 1)
            near_brow = smoothstep(1.4, 0.0, distance) * self.skin
            inner = self.around(layout.brow(side, np.array(0.0)), 1.3)
            outer = self.around(layout.brow(side, np.array(1.0)), 1.4)
            shapes[f"browDown_{suffix}"] = self.slide(-0.12 * sign * near_brow, -0.32 * near_brow)
            shapes[f"browOuterUp_{suffix}"] = self.slide(0.0 * outer, 0.4 * outer)
            shapes[f"cheekSquint_{suffix}"] = self.slide(0.0 * self.x, 0.24 * self.around(cheek_centre, 1.5))
            wing = self.around((sign * 1.05, i.nose_tip_y + 0.3), 0.75)
            shapes[f"noseSneer_{suffix}"] = self.slide(0.03 * sign * wing, 0.22 * wing, 0.05 * wing)
            if side == 0:
                inner_both = inner
            else:
                inner_both = inner_both + inner
        shapes["browInnerUp"] = self.slide(0.0 * inner_both, 0.45 * inner_both)
        puff = sum(self.around((s * 4.2, i.mouth_y + 0.4), 1.7) for s in (1.0, -1.0))
        shapes["cheekPuff"] = self.move(puff, (0.0, 0.0, 0.7))
        return shapes


# --- assembly --------------------------------------------------------------------------------------------

def build_rig(seed=0):
    """Make the demo face rig for one identity.

    Parameters
    ----------
    seed : int
        Chooses the identity (proportions and colours) and the skin's vertex layout.

    Returns
    -------
    Rig
    """
    from talkmesh.studio.textures import make_textures

    identity = Identity.from_seed(seed)
    layout = Layout(identity)
    rng = np.random.default_rng([seed, 2])
    builder = _SkinBuilder(layout, rng)
    builder.add_contours()
    builder.add_feature_anchors()
    rest2d, skin_faces = builder.fill_and_triangulate()
    skin = np.column_stack([rest2d, layout.depth(rest2d[:, 0], rest2d[:, 1])])
    width = identity.face_half_width
    top, bottom = layout.centre_y + identity.face_half_height, layout.centre_y - identity.face_half_height
    skin_uv = np.column_stack([(rest2d[:, 0] + width) / (2 * width), (top - rest2d[:, 1]) / (top - bottom)])

    inner_lip, inner_lip_faces, inner_lip_anchors = _inner_lips(builder, skin, offset=len(skin))
    parts = [(skin, skin_faces, skin_uv, SKIN),
             # its triangles also use skin vertices, so they are given counted from the strip's own start
             (inner_lip, inner_lip_faces - len(skin), np.full((len(inner_lip), 2), 0.5), INNER_LIP)]
    for centre in layout.eyeball_centres:
        vertices, faces, uv = _eyeball(centre, layout.eyeball_radius)
        parts.append((vertices, faces, uv, EYEBALL))
    slit = identity.mouth_y
    teeth_half_width = identity.mouth_half_width * 0.95
    rows, columns = 5, 29
    # upper teeth hang from the gum down past the slit; lower teeth stand behind them; v = 0 at each gum
    # at rest the teeth stand a little apart behind the slit, so closed lips show a dark line
    for gum_y, edge_y, back, part_id in ((slit + 0.72, slit - 0.1, 0.62, UPPER_TEETH),
                                         (slit - 0.85, slit - 0.2, 0.78, LOWER_TEETH)):
        vertices, uv = _arch(layout, gum_y, edge_y, back, rows, columns, teeth_half_width)
        faces = _grid_faces(rows, columns, 0)
        parts.append((vertices, faces if gum_y > edge_y else faces[:, [0, 2, 1]], uv, part_id))
    tongue_rows, tongue_columns = 7, 15
    tx = np.linspace(-identity.mouth_half_width * 0.75, identity.mouth_half_width * 0.75, tongue_columns)
    tz = np.linspace(0.0, 2.2, tongue_rows)
    xx, zz = np.meshgrid(tx, tz)
    lip_front = layout.base_depth(0.0, slit)
    tongue = np.stack([xx, slit - 0.55 - 0.5 * (xx / tx[-1]) ** 2 + 0.25 * np.exp(-(zz - 0.9) ** 2),
                       lip_front - 1.05 - zz], -1).reshape(-1, 3)
    tongue_faces = _grid_faces(tongue_rows, tongue_columns, 0)[:, [0, 2, 1]]
    tongue_uv = np.stack([(xx - tx[0]) / (tx[-1] - tx[0]), zz / tz[-1]], -1).reshape(-1, 2)
    parts.append((tongue, tongue_faces, tongue_uv, TONGUE))
    cup, cup_uv = _cup(layout, 0.9, identity.mouth_half_width * 1.25, 2.3, 2.6)
    parts.append((cup, _grid_faces(12, 20, 0), cup_uv, CAVITY))

    vertices, faces, uvs, vertex_part = [], [], [], []
    offset = 0
    for part_vertices, part_faces, part_uv, part_id in parts:
        vertices.append(part_vertices)
        faces.append(np.asarray(part_faces) + offset)
        uvs.append(part_uv)
        vertex_part.append(np.full(len(part_vertices), part_id, np.int8))
        offset += len(part_vertices)
    neutral = np.concatenate(vertices)
    faces = np.concatenate(faces).astype(np.int32)
    faces = _drop_degenerate(neutral, faces)
    neutral, faces, kept = _drop_unreferenced(neutral, faces)
    part = np.concatenate(vertex_part)[kept]
    uv = np.concatenate(uvs)[kept]
    face_part = part[faces].max(axis=1)  # inner-lip strips share their edge with the skin
    old_to_new = -np.ones(len(kept), np.int64)
    old_to_new[kept] = np.arange(kept.sum())

    lip_side = np.zeros(len(neutral))
    lip_side[old_to_new[builder.upper_lip_chain[1:-1]]] = 1
    lip_side[old_to_new[builder.lower_lip_chain[1:-1]]] = -1
    lid_side = np.zeros((2, len(neutral)))
    for side, (upper_ids, lower_ids) in enumerate(builder.lid_chains):
        lid_side[side, old_to_new[upper_ids[1:-1]]] = 1
        lid_side[side, old_to_new[lower_ids[1:-1]]] = -1
    shapes = _ShapeMaker(layout, neutral, part, lip_side, lid_side).make()
    strip, anchor = old_to_new[len(skin) + np.arange(len(inner_lip))], old_to_new[inner_lip_anchors]
    for offsets in shapes.values():
        offsets[strip] = offsets[anchor]  # the inner lips move rigidly with their lip edge
    shapes = {name: np.where(np.abs(offset) < 1e-12, 0.0, offset) for name, offset in sorted(shapes.items())}
    feature_vertices = old_to_new[np.array(builder.feature_ids)]
    regions = _regions(layout, neutral, part)
    return Rig(neutral=neutral, faces=faces, shapes=shapes, uv=uv, part=part, face_part=face_part,
               textures=make_textures(layout, seed), feature_vertices=feature_vertices, regions=regions,
               face_plane=_rigid_face_plane(layout, neutral, part), identity=identity)


def _drop_degenerate(vertices, faces):
    a, b, c = vertices[faces[:, 0]], vertices[faces[:, 1]], vertices[faces[:, 2]]
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    return faces[area > 1e-8]


def _drop_unreferenced(vertices, faces):
    used = np.zeros(len(vertices), bool)
    used[faces.ravel()] = True
    remap = np.cumsum(used) - 1
    return vertices[used], remap[faces].astype(np.int32), used


def _regions(layout, vertices, part):
    i = layout.identity
    skin = part == SKIN
    x, y = vertices[:, 0], vertices[:, 1]
    inside_lip = np.abs(layout.lip_distance(x, y)) <= 1.0
    within_mouth = np.abs(x) <= i.mouth_half_width + 0.14
    lips = skin & inside_lip & within_mouth
    mouth = skin & (((x / (i.mouth_half_width + 1.0)) ** 2 + ((y - i.mouth_y) / 2.0) ** 2) < 1.0)
    lips |= part == INNER_LIP
    regions = {"lips": lips, "mouth": mouth | lips | np.isin(part, (UPPER_TEETH, LOWER_TEETH, TONGUE))}
    for side, name in ((0, "left_eye"), (1, "right_eye")):
        cx, cy = layout.eye_centres[side]
        regions[name] = (skin & (((x - cx) / (i.eye_half_width + 0.5)) ** 2 + ((y - cy) / 1.1) ** 2 < 1.0)) | (
            (part == EYEBALL) & (np.sign(x) == np.sign(cx)))
    regions["face"] = skin
    return {name: np.flatnonzero(mask) for name, mask in regions.items()}


def _rigid_face_plane(layout, vertices, part):
    """Least-squares plane through forehead, temples, cheeks and nose bridge: what a head tracker holds on to."""
    i = layout.identity
    x, y, z = vertices.T
    rigid = (part == SKIN) & (y > i.nose_tip_y) & layout.inside_outline(x, y, margin=1.0)
    for cx, cy in layout.eye_centres:
        rigid &= ((x - cx) / 2.0) ** 2 + ((y - cy) / 1.2) ** 2 > 1.0
    return fit_plane(vertices[rigid])


def fit_plane(points):
    """Least-squares plane through points (k, 3): a point on it and its unit normal facing +z. (2, 3)"""
    centre = points.mean(axis=0)
    normal = np.linalg.svd(points - centre)[2][-1]
    return np.stack([centre, normal if normal[2] >= 0 else -normal])
