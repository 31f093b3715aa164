"""From tracked 2D points to targets for the mesh's 48 feature vertices (algorithms.md 4.2).

Under a frontal orthographic view, a feature point's image displacement from the neutral (reference) frame
is scaled into mesh units by the bounding-box ratio of its region (right eye, left eye, mouth, or the whole
face), per axis, and added to the neutral feature vertex:

    v_i(t) = v_i(0) + ( s_r,x * dP_i,x(t),  -s_r,y * dP_i,y(t),  0 ),    dP_i(t) = P_i(t) - P_i(0)

with ``s_r = (w_r^M / w_r^I, h_r^M / h_r^I)`` the ratio of the region's box on the neutral mesh (x, y) to its
box among the reference-frame points. The image y axis points down and the mesh's up, hence the sign. The
ratios are computed once, on the neutral frame: per-frame boxes would collapse during blinks and mouth
opening.
"""
from dataclasses import dataclass

import numpy as np

from talkmesh.core.errors import InputError
from talkmesh.core.features import FACE, FEATURE_INDEX, LEFT_EYE, MOUTH, RIGHT_EYE, feature_region

REGIONS = {"right_eye": RIGHT_EYE, "left_eye": LEFT_EYE, "mouth": MOUTH, "face": FACE}

# Points that expressions barely move, for the head pose: eye corners, nose bridge and wings, upper cheeks.
# The nose tip is left out: it stands furthest from the others in depth, where an affine camera is least true.
RIGID_POINTS = tuple(FEATURE_INDEX[name] for name in (
    "right_eye_outer", "right_eye_inner", "left_eye_inner", "left_eye_outer", "nose_bridge", "nose_right_wing",
    "nose_left_wing", "right_cheek", "left_cheek"))


def remove_head_pose(points, neutral_feature_vertices, reference=0, rigid=RIGID_POINTS):
    """Undo head motion with the face's 3D shape: where each point would be in the reference frame's pose.

    Per frame, an affine camera ``p ~ C [X, 1]`` ((2, 4), any rotation, scale and shift under weak
    perspective) is fitted by least squares to the ``rigid`` points and the neutral mesh's feature vertices
    ``X``. Each point's head-frame position is then solved from its two image coordinates with its depth
    held at the neutral vertex's (the orthographic assumption of the mapping), and projected with the
    reference frame's camera. Unlike a homography of one face plane, this moves lips and chin, which stand
    in front of that plane, by their own parallax when the head turns.

    Parameters
    ----------
    points : (T, 48, 2) float
        Tracked image points (pixels, y down).
    neutral_feature_vertices : (48, 3) float
        The neutral mesh's feature vertices (mesh units, y up).
    reference : int
        The frame whose pose the points are brought to (the neutral frame).
    rigid : sequence of int
        Points that expressions do not move; at least four, not all in one plane.

    Returns
    -------
    (T, 48, 2) float64
    """
    points = np.asarray(points, np.float64)
    vertices = np.asarray(neutral_feature_vertices, np.float64)
    homogeneous = np.column_stack([vertices, np.ones(len(vertices))])                    # (48, 4)
    rigid = list(rigid)
    cameras = np.stack([np.linalg.lstsq(homogeneous[rigid], frame[rigid], rcond=None)[0].T for frame in points])
    depth_part = vertices[None, :, 2:3] * cameras[:, None, :, 2] + cameras[:, None, :, 3]  # (T, 48, 2)
    planar = np.linalg.solve(cameras[:, None, :, :2], (points - depth_part)[..., None])[..., 0]
    head = np.concatenate([planar, np.broadcast_to(homogeneous[None, :, 2:], planar.shape[:2] + (2,))], axis=-1)
    return head @ cameras[reference].T


def camera_matrix(field_of_view_deg, size):
    """Pinhole intrinsics (3, 3) of a camera with square pixels and the principal point at the frame's centre.

    Parameters
    ----------
    field_of_view_deg : float
        Horizontal field of view, degrees (a lens's focal length f on a sensor of width w: 2 atan(w / 2f)).
    size : (int, int)
        Frame width and height, pixels.
    """
    width, height = (float(value) for value in size)
    if not 0 < field_of_view_deg < 180:
        raise InputError("tracking.field_of_view_deg", f"is {field_of_view_deg!r}",
                         "give the camera's horizontal field of view in degrees (0 to 180), or null")
    focal = (width / 2) / np.tan(np.radians(field_of_view_deg) / 2)
    return np.array([[focal, 0.0, (width - 1) / 2], [0.0, focal, (height - 1) / 2], [0.0, 0.0, 1.0]])


def estimate_field_of_view(points, neutral_feature_vertices, size, rigid=RIGID_POINTS, frame_count=30,
                           candidates_deg=np.arange(8.0, 90.1, 2.0)):
    """The camera's horizontal field of view that best explains the rigid points, or None when they do not tell.

    For each candidate, the head pose of ``frame_count`` frames spread over the clip is found by PnP and the
    rigid points' reprojection error summed. When the neutral mesh is the filmed face (the demo, or an actor
    scanned for the examples) the error has a clear minimum at the true field of view; on another person's
    face the mesh's rigid points do not fit exactly and the error only falls as the view widens. A minimum
    inside the range that is under 0.7 of the error at both ends is taken (refined by a parabola through
    its neighbours); otherwise None, and the caller keeps an affine camera.

    Parameters
    ----------
    points : (T, 48, 2) float
    neutral_feature_vertices : (48, 3) float
    size : (int, int)
        Frame width and height, pixels.

    Returns
    -------
    float or None
        Degrees.
    """
    import cv2

    points = np.asarray(points, np.float64)
    vertices = np.asarray(neutral_feature_vertices, np.float64)[list(rigid)]
    chosen = np.unique(np.linspace(0, len(points) - 1, min(frame_count, len(points))).astype(int))
    frames = points[chosen][:, list(rigid)]
    errors = []
    for candidate in candidates_deg:
        camera, total = camera_matrix(candidate, size), 0.0
        for frame in frames:
            pose = _rigid_pose(vertices, frame, camera)
            if pose is None:
                return None
            projected = cv2.projectPoints(vertices, *pose, camera, None)[0][:, 0]
            total += float(np.sum((projected - frame) ** 2))
        errors.append(total)
    errors = np.asarray(errors)
    best = int(np.argmin(errors))
    if best in (0, len(errors) - 1) or errors[best] >= 0.7 * min(errors[0], errors[-1]):
        return None
    before, at, after = errors[best - 1:best + 2]
    shift = 0.5 * (before - after) / max(before - 2 * at + after, np.finfo(float).tiny)
    return float(candidates_deg[best] + np.clip(shift, -1, 1) * (candidates_deg[1] - candidates_deg[0]))


def _rigid_pose(vertices, pixels, camera, start=None):
    """The pose that projects (r, 3) ``vertices`` onto (r, 2) ``pixels``: OpenCV's rotation vector and
    translation (3, 1), refined by Levenberg-Marquardt from ``start`` (such a pair) or, without one, from
    SQPnP's global solution. None where no pose in front of the camera fits (degenerate points)."""
    import cv2

    def in_front(found, rotation, translation):
        return (rotation, translation) if found and translation[2, 0] > 0 else None

    pixels = np.ascontiguousarray(pixels)  # OpenCV wants the (r, 2) points contiguous
    fallback = None
    try:
        if start is None:
            start = fallback = in_front(*cv2.solvePnP(vertices, pixels, camera, None, flags=cv2.SOLVEPNP_SQPNP))
            if start is None:
                return None
        refined = in_front(*cv2.solvePnP(vertices, pixels, camera, None, start[0].copy(), start[1].copy(),
                                         useExtrinsicGuess=True, flags=cv2.SOLVEPNP_ITERATIVE))
    except cv2.error:  # OpenCV asserts on degenerate points
        return fallback
    return refined if refined is not None else fallback


class PerspectiveHead:
    """The head's pose in every frame under a pinhole camera, and image points taken back into the head frame.

    Per frame, the rotation and translation that project the neutral mesh's ``rigid`` feature vertices onto
    the tracked points (``cv2.solvePnP``, iterated from the previous frame's pose). A point is taken back to
    the head frame by intersecting its viewing ray with the plane of a given head-frame depth, so a lip that
    moves towards or away from the camera (the chin as the jaw opens, lips in a pucker) no longer shows as an
    x,y motion, which an affine camera cannot tell apart: the depths come from the solved mesh
    (:func:`talkmesh.meshik.animate` solves twice).

    Parameters
    ----------
    points : (T, 48, 2) float
        Tracked image points (pixels, y down).
    neutral_feature_vertices : (48, 3) float
        The neutral mesh's feature vertices (mesh units, y up, +z towards the camera).
    camera : (3, 3) float
        Intrinsics, e.g. from :func:`camera_matrix`.
    rigid : sequence of int
        Points that expressions do not move; at least four, not all in one plane.
    where : str
        What the points came from, for the message when no pose fits the first frame.

    Attributes
    ----------
    rotations : (T, 3, 3) float64
    translations : (T, 3) float64
        ``pixel ~ camera @ (rotations[t] @ X + translations[t])`` for head-frame X.
    """

    def __init__(self, points, neutral_feature_vertices, camera, rigid=RIGID_POINTS, where="the tracked points"):
        import cv2

        self.points = np.asarray(points, np.float64)
        self.camera = np.asarray(camera, np.float64)
        vertices = np.asarray(neutral_feature_vertices, np.float64)
        rigid = list(rigid)
        rotations, translations = [], []
        pose = None
        for frame in self.points:
            found = _rigid_pose(vertices[rigid], frame[rigid], self.camera, start=pose)
            if found is not None:
                pose = found
            elif pose is None:
                raise InputError(where, "gives no head pose in its first frame: the rigid points (eye corners, "
                                        "nose, cheeks) do not fit the neutral mesh's in any pose in front of the "
                                        "camera",
                                 "check the first frame's points and the camera's field of view "
                                 "(tracking.field_of_view_deg), or set it to null for an affine camera")
            # a later frame without a pose keeps the previous frame's
            rotations.append(cv2.Rodrigues(pose[0])[0])
            translations.append(pose[1][:, 0].copy())
        self.rotations, self.translations = np.stack(rotations), np.stack(translations)

    def head_xy(self, frame, depth):
        """Head-frame x, y of one frame's points at head-frame depths ``depth`` (48,). Returns (48, 2) float64.

        With ``M = K R`` and ``m = K t``, a point at pixel (u, v) and depth z satisfies
        ``u (M_3 . X + m_3) = M_1 . X + m_1`` and likewise for v: two linear equations in x and y.
        """
        pixels = self.points[frame]
        projection = self.camera @ self.rotations[frame]
        offset = self.camera @ self.translations[frame]
        depth = np.asarray(depth, np.float64)
        system = np.empty((len(pixels), 2, 2))
        right_side = np.empty((len(pixels), 2))
        for axis in range(2):
            system[:, axis] = projection[axis, :2] - pixels[:, axis, None] * projection[2, :2]
            right_side[:, axis] = (pixels[:, axis] * (projection[2, 2] * depth + offset[2])
                                   - projection[axis, 2] * depth - offset[axis])
        return np.linalg.solve(system, right_side[..., None])[..., 0]


@dataclass(frozen=True)
class FeatureMapping:
    """Image-to-mesh mapping of the 48 feature points, fixed on the neutral frame.

    Attributes
    ----------
    points0 : (48, 2) float64
        Reference-frame image points (pixels, y down).
    vertices0 : (48, 3) float64
        Neutral-mesh feature vertices (mesh units, y up).
    scale : (48, 2) float64
        Per point, its region's (x, y) ratio of mesh units per pixel.
    ratios : dict of str to (2,) float64
        The four regions' ratios, by region name.
    """

    points0: np.ndarray
    vertices0: np.ndarray
    scale: np.ndarray
    ratios: dict

    @classmethod
    def from_neutral(cls, points0, neutral_feature_vertices, isotropic=False):
        """Compute the four regions' bounding-box ratios once.

        Parameters
        ----------
        points0 : (48, 2) float
            The tracked points on the reference frame, whose expression the neutral mesh shares.
        neutral_feature_vertices : (48, 3) float
            The neutral mesh's feature vertices, in tracking-point order.
        isotropic : bool
            One ratio per region (the mean of the width and height ratios) instead of one per axis.

        Returns
        -------
        FeatureMapping

        Raises
        ------
        InputError
            If the shapes are wrong, a value is not finite, or a region's box is flat in the image.
        """
        points0 = np.asarray(points0, np.float64)
        vertices0 = np.asarray(neutral_feature_vertices, np.float64)
        if points0.shape != (48, 2) or not np.isfinite(points0).all():
            raise InputError("tracking.points", f"reference points have shape {points0.shape} or are not finite",
                             "give 48 finite [x, y] points")
        if vertices0.shape != (48, 3) or not np.isfinite(vertices0).all():
            raise InputError("meshes.feature_vertices", f"feature vertices have shape {vertices0.shape}, not (48, 3)",
                             "list 48 vertex ids in tracking-point order")
        ratios = {}
        for name, ids in REGIONS.items():
            image_box = np.ptp(points0[list(ids)], axis=0)
            mesh_box = np.ptp(vertices0[list(ids), :2], axis=0)
            if (image_box < 1e-6).any() or (mesh_box < 1e-12).any():
                where = "tracking.points" if (image_box < 1e-6).any() else "meshes.feature_vertices"
                raise InputError(where, f"the {name.replace('_', ' ')} points span a box of {image_box} px "
                                        f"in the image and {mesh_box} on the mesh (a flat box has no scale)",
                                 "check that the points and vertices are in tracking-point order and distinct")
            ratio = mesh_box / image_box
            ratios[name] = np.full(2, ratio.mean()) if isotropic else ratio
        scale = np.stack([ratios[feature_region(i)] for i in range(48)])
        return cls(points0=points0, vertices0=vertices0, scale=scale, ratios=ratios)

    def targets(self, points, depth=False):
        """Mesh-space targets of the feature vertices for tracked points.

        Parameters
        ----------
        points : (48, 2) or (T, 48, 2) float
            Tracked image points (pixels, y down), head motion already removed (see :func:`talkmesh.corpus.homography.stabilize_points`).
        depth : bool
            Also return z, kept at the neutral mesh's value (algorithms.md 5.6, option B).

        Returns
        -------
        (..., 48, 2) float64, or (..., 48, 3) with ``depth``
            x, y (and z) in mesh units, y up.
        """
        points = np.asarray(points, np.float64)
        if points.shape[-2:] != (48, 2):
            raise ValueError(f"points must be (..., 48, 2), got {points.shape}")
        delta = (points - self.points0) * self.scale
        delta[..., 1] *= -1.0  # image y runs down, mesh y up
        xy = self.vertices0[:, :2] + delta
        if not depth:
            return xy
        z = np.broadcast_to(self.vertices0[:, 2], xy.shape[:-1])[..., None]
        return np.concatenate([xy, z], axis=-1)
