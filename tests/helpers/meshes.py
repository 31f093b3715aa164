"""Small synthetic meshes for the example-set and MeshIK tests, and the demo rig as meshik_prepare writes it."""
import numpy as np


def wavy_grid(columns=24, rows=20):
    """A bumpy rectangular sheet: (columns * rows, 3) vertices and its triangles."""
    x, y = np.meshgrid(np.linspace(0, 1.2, columns), np.linspace(0, 1, rows), indexing="ij")
    vertices = np.column_stack([x.ravel(), y.ravel(), 0.1 * np.sin(5 * x.ravel()) * np.cos(4 * y.ravel())])
    ids = np.arange(columns * rows).reshape(columns, rows)
    corner, right, far, up = ids[:-1, :-1].ravel(), ids[1:, :-1].ravel(), ids[1:, 1:].ravel(), ids[:-1, 1:].ravel()
    faces = np.concatenate([np.column_stack([corner, right, far]), np.column_stack([corner, far, up])])
    return vertices, faces


def bend(vertices, angle, start=0.4, length=0.8):
    """Roll the part of the sheet right of ``start`` around an axis parallel to y, by ``angle`` radians."""
    curvature = angle / length
    arc = np.clip(vertices[:, 0] - start, 0, length)
    beyond = vertices[:, 0] - start - arc
    theta = curvature * arc
    radius = 1 / curvature - vertices[:, 2]
    bent = vertices.copy()
    bent[:, 0] = np.where(arc > 0, start + radius * np.sin(theta) + beyond * np.cos(theta), vertices[:, 0])
    bent[:, 2] = np.where(arc > 0, 1 / curvature - radius * np.cos(theta) + beyond * np.sin(theta), vertices[:, 2])
    return bent


def bulge(vertices):
    """A depth bulge that comes with an in-plane stretch, so x and y tell how far it went."""
    x, y = vertices[:, 0], vertices[:, 1]
    return vertices + np.column_stack([0.15 * x * (1.2 - x), 0 * x, 0.3 * np.sin(np.pi * x / 1.2) * np.sin(np.pi * y)])


def stretch(vertices):
    return vertices * [1.0, 1.3, 1.0]


# The MeshIK sheet: (480, 3) vertices, its faces, and four examples (itself, bent, bulged, stretched).
VERTICES, FACES = wavy_grid()
EXAMPLES = [VERTICES, bend(VERTICES, 1.2), bulge(VERTICES), stretch(VERTICES)]
# Handles: the clamped left edge's ends, points along the middle and the free right edge.
HANDLES = np.array([0, 19, 150, 169, 250, 269, 330, 349, 410, 429, 460, 470, 479])


def prepared_rig(rig):
    """The rig as meshik_prepare writes it: its neutral and shapes (k + 1, n, 3), faces, feature vertices."""
    return {"vertices": np.concatenate([rig.neutral[None], rig.pose_sequence(np.eye(len(rig.shapes)))]),
            "faces": np.asarray(rig.faces, np.int64), "handles": np.asarray(rig.feature_vertices), "reference": 0}
