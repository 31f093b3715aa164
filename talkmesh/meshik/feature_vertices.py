"""The 48 feature vertices of a user's example meshes: given, listed beside the meshes, or found on a render.

Where they come from, first found first (:func:`choose_feature_vertices`):

1. the file ``meshes.feature_vertices`` names (48 ids in :data:`talkmesh.core.features.FEATURE_NAMES` order,
   a JSON list or ``{"vertices": [...]}`` as the studio writes it);
2. ``feature_vertices.json`` beside the meshes (the same);
3. ``vertex_indices.json`` beside the meshes with the 68 iBUG landmark vertex ids under
   ``idx_to_landmark_verts`` (as the ICT Face Model ships), taken the detector's way
   (:func:`features_from_ibug68`);
4. found on frontal renders of the neutral mesh (:func:`find_feature_vertices`).

"Beside the meshes" is the folder ``meshes.examples`` names, or the neutral mesh file's folder when it is a
glob or a list of files.

Found on a render
    The neutral mesh is rendered from the front with the project's renderer (:mod:`talkmesh.core.render`), in
    a plain skin colour under a few lightings, and the face landmark detector (:mod:`talkmesh.tracking.landmarks`)
    finds the 48 points on each render; their mean position per point is taken back to the mesh through the
    z-buffer of its skin (the connected part most points fall on: not its eyeballs, lashes or teeth): the skin
    seen there (the front layer, so not the mouth's inside between closed lips nor the side of the head just
    off the cheek's outline), and the visible vertex nearest to it in 3D. Image and mesh thus use the
    detector's one definition of each point, which is what tracking a real video with the same detector gives
    (its jaw line is iBUG 1, 4, 6, 7, 8, 9, 10, 12 and 15, not 0, 2, ..., 16).
From 68 iBUG landmark vertices
    Each point is the vertex nearest (in 3D) to the mean of the landmark vertices the detector makes it from
    (:data:`talkmesh.tracking.landmarks.IBUG68_TO_POINTS`: the jaw line above, each eye's top and bottom the
    middle of two lid landmarks, the nose tip 0.7 of iBUG 30 and 0.3 of 33, below the lower lip the middle of 57
    and 8), among the face's vertices: those the caller gives (the studio: ICT's face area), else the connected
    parts of the mesh the landmarks lie on (so not the eyeballs under the lids' middle points).
Frame
    The meshes are taken as y up and z out of the face (ICT, ARKit, glTF, the demo rig), else z up and the face
    towards -y (Blender's front view); a render with no face found in either is refused with the fix (give
    ``meshes.feature_vertices``). Units do not matter: the view is framed on the mesh's bounding box, then on
    the face the detector found.
Accuracy (``benchmarks/feature_vertices.py``)
    Mean distance to the listed vertices, in % of the outer eye corners' distance: the ICT Face Model's neutral
    head 4.9 % from the ids of its iBUG-68 list (eyes 3.0, brows 8.3, nose 5.0, lips 2.6, jaw line 8.8, worst
    point 13.9: the left upper jaw); the demo rig 7.1 % from its own ids (worst 21: a cheek). 2 to 3 s a mesh.
"""
import glob
import json
from pathlib import Path

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from talkmesh.core.errors import InputError
from talkmesh.core.features import EYE_OUTER_CORNERS, FEATURE_NAMES
from talkmesh.core.geometry import vertex_normals
from talkmesh.core.progress import log
from talkmesh.core.render import Camera, DirectionalLight, rasterize, shade
from talkmesh.meshik.examples import check_vertex_ids, read_vertex_ids
from talkmesh.tracking.landmarks import IBUG68_TO_POINTS, detect_face_points

FEATURE_FILE = "feature_vertices.json"
LANDMARK_FILE = "vertex_indices.json"
MESH_SUFFIXES = (".obj", ".ply")  # as talkmesh.meshik.examples reads
GIVE_THEM = ("give meshes.feature_vertices: a JSON list of the 48 vertex ids in the order of "
             "talkmesh.core.features.FEATURE_NAMES")

RENDER_SIZE = 640
FIELD_OF_VIEW_DEG = 20.0
FACE_FILL = 0.5  # the second render's width is twice the detected face box's
SUPERSAMPLE = 2
NEAR_FRACTION = 0.05  # of the eye span in the image: how far from a point its skin sample may be
FRONT_FRACTION = 0.3  # of the eye span: how far behind the window's nearest sample the front layer reaches
SKIN_BGR = (0.55, 0.65, 0.85)
# Key light from the front and above, from the upper left with a fill, from high above: the detector's points
# are averaged over the renders where it finds the face.
LIGHTINGS = (
    (DirectionalLight((0.0, -0.3, -1.0), (0.8, 0.8, 0.8)),),
    (DirectionalLight((-0.5, -0.6, -1.0), (0.75, 0.75, 0.75)), DirectionalLight((0.8, -0.1, -0.6), (0.25, 0.25, 0.25))),
    (DirectionalLight((0.0, -1.0, -0.6), (0.9, 0.9, 0.9)),),
)
# Rotations taking a mesh frame to y up and z out of the face.
ORIENTATIONS = {
    "y up, z forward": np.eye(3),
    "z up, -y forward": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]]),
}


# --- the sources, in order -----------------------------------------------------------------------------------

def choose_feature_vertices(neutral, faces, folder, given=None, neutral_path=None):
    """The 48 feature vertex ids of example meshes, from the first source there is (see the module docstring).

    Parameters
    ----------
    neutral : (n, 3) float64
        The neutral example, at full resolution.
    faces : (m, 3) int
    folder : str or Path
        The folder beside the meshes (:func:`beside_meshes`).
    given : str or Path, optional
        The ``meshes.feature_vertices`` file.
    neutral_path : str or Path, optional
        The neutral mesh's file, named when no face is found on its render.

    Returns
    -------
    ids : (48,) int64
        Distinct vertex ids in :data:`talkmesh.core.features.FEATURE_NAMES` order.
    source : str
        Where they came from: a file, or ``found on frontal renders of <neutral>``.
    """
    if given is not None:
        ids, source = read_feature_file(given, len(neutral)), str(given)
    else:
        found = feature_vertices_beside(folder, neutral, faces=faces)
        if found is None:
            where = folder if neutral_path is None else neutral_path
            return find_feature_vertices(neutral, faces, where), f"found on frontal renders of {where}"  # logs it
        ids, source = found[0], str(found[1])
    log.info(f"feature vertices from {source}")
    return ids, source


def beside_meshes(source, neutral_name):
    """The folder beside example meshes and the neutral mesh's file.

    Parameters
    ----------
    source : str, Path or sequence of str/Path
        A folder, a glob or a list of mesh files (``meshes.examples``).
    neutral_name : str
        The neutral example's name (file stem).

    Returns
    -------
    folder : Path
        ``source`` when it is a folder, else the neutral mesh's folder.
    neutral_path : Path or None
    """
    folder = Path(source) if isinstance(source, (str, Path)) and Path(source).is_dir() else None
    if folder is not None:
        paths = list(folder.iterdir())
    else:
        paths = [Path(name) for name in (glob.glob(str(source)) if isinstance(source, (str, Path)) else source)]
    neutral_path = next((path for path in paths if path.stem == neutral_name and path.suffix.lower() in MESH_SUFFIXES
                         and path.is_file()), None)
    if folder is None:
        folder = Path(".") if neutral_path is None else neutral_path.parent
    return folder, neutral_path


def read_feature_file(path, vertex_count):
    """48 feature vertex ids from a JSON list, or ``{"vertices": [...]}`` as the studio writes it. (48,) int64"""
    ids = read_vertex_ids(path, vertex_count)
    if len(ids) != len(FEATURE_NAMES):
        raise InputError(path, f"has {len(ids)} vertex ids, tracking gives {len(FEATURE_NAMES)} points",
                         "list the 48 feature vertices in tracking-point order (talkmesh/core/features.py)")
    return ids


def feature_vertices_beside(folder, neutral, candidates=None, faces=None):
    """The 48 feature vertices a folder of meshes lists: its ``feature_vertices.json``, else the 68 iBUG
    landmarks of its ``vertex_indices.json``; None when it has neither.

    Parameters
    ----------
    folder : str or Path
    neutral : (n, 3) float64
    candidates : (k,) int, optional
        The face's vertices, which the points taken from the landmarks may be (:func:`features_from_ibug68`).
        By default the connected parts of the mesh that hold a landmark (:func:`landmark_parts`; on the ICT
        head its face, head, neck and sockets: the same 48 vertices as its face area), or all vertices without
        ``faces``.
    faces : (m, 3) int, optional

    Returns
    -------
    ((48,) int64, Path) or None
        The ids and the file they came from.
    """
    folder = Path(folder)
    feature_file, landmark_file = folder / FEATURE_FILE, folder / LANDMARK_FILE
    if feature_file.is_file():
        return read_feature_file(feature_file, len(neutral)), feature_file
    if landmark_file.is_file():
        landmarks = read_ibug68_landmarks(landmark_file, len(neutral))
        if landmarks is not None:
            if candidates is None:
                candidates = np.arange(len(neutral)) if faces is None else landmark_parts(landmarks, faces,
                                                                                         len(neutral))
            return features_from_ibug68(landmarks, neutral, candidates), landmark_file
        log.info(f"{landmark_file}: no 68-entry idx_to_landmark_verts list, not used for the feature vertices")
    return None


def read_ibug68_landmarks(path, vertex_count):
    """The 68 iBUG landmark vertex ids of a ``vertex_indices.json`` (``idx_to_landmark_verts``), or None when
    it holds no 68-entry list there. (68,) int64"""
    try:
        landmarks = json.loads(Path(path).read_text())
    except (OSError, ValueError) as error:
        raise InputError(path, f"cannot be read as JSON ({error})", "write it as JSON, or remove it") from None
    landmarks = landmarks.get("idx_to_landmark_verts") if isinstance(landmarks, dict) else None
    if not isinstance(landmarks, list) or len(landmarks) != 68:
        return None
    return check_vertex_ids(landmarks, vertex_count, path)


def features_from_ibug68(landmarks, neutral, candidates):
    """The 48 feature vertices from 68 iBUG landmark vertex ids, as the face landmark detector makes its points.

    Each point is the candidate vertex nearest (in 3D) to the mean of the landmark vertices
    :data:`talkmesh.tracking.landmarks.IBUG68_TO_POINTS` weighs it from, so a mesh's handle lies where tracking a
    video puts the point (the jaw line from iBUG 1, 4, 6, 7, 8, 9, 10, 12, 15; an eye's top and bottom between two
    lid landmarks; the nose tip 0.7 of 30 and 0.3 of 33; below the lower lip half way from 57 to 8). The ids are
    distinct: where two points want one vertex, the nearer keeps it and the other takes its next nearest.

    Parameters
    ----------
    landmarks : (68,) int
        Vertex ids of iBUG landmarks 0 to 67.
    neutral : (n, 3) float64
    candidates : (k,) int
        The vertices the points may be: the face's (so not the eyeballs under the lids' middle points).

    Returns
    -------
    (48,) int64
        In :data:`talkmesh.core.features.FEATURE_NAMES` order.
    """
    landmarks = check_vertex_ids(landmarks, len(neutral), "68-landmark vertex ids")
    candidates = np.unique(np.asarray(candidates, dtype=np.int64))
    targets = IBUG68_TO_POINTS @ neutral[landmarks]
    chosen = nearest_distinct(neutral[candidates], targets)
    if (chosen < 0).any():
        raise InputError("68-landmark feature vertices", f"{len(candidates)} candidate vertices for 48 points",
                         "give the face's vertices as candidates")
    return candidates[chosen]


def landmark_parts(landmarks, faces, vertex_count):
    """The vertices of the mesh's connected parts that hold at least one of ``landmarks``. (k,) int64"""
    part = connected_parts(vertex_count, np.asarray(faces, dtype=np.int64))
    return np.flatnonzero(np.isin(part, part[np.asarray(landmarks, dtype=np.int64)]))


def nearest_distinct(positions, targets):
    """For each target the nearest position, all distinct: the target nearest to its position chooses first, and a
    target whose nearest is taken gets its next nearest.

    Parameters
    ----------
    positions : (k, 3) float64
    targets : (p, 3) float64

    Returns
    -------
    (p,) int64
        Rows of ``positions``; -1 where there are fewer positions than targets.
    """
    neighbours = min(len(positions), len(targets))  # enough for a free one: at most p - 1 are taken before
    distances, nearest = cKDTree(positions).query(targets, k=neighbours)
    distances, nearest = distances.reshape(len(targets), -1), nearest.reshape(len(targets), -1)
    chosen = np.full(len(targets), -1, dtype=np.int64)
    taken = set()
    for target in np.argsort(distances[:, 0], kind="stable"):
        for option in nearest[target]:
            if int(option) not in taken:
                chosen[target] = option
                taken.add(int(option))
                break
    return chosen


# --- found on a render ---------------------------------------------------------------------------------------

def find_feature_vertices(vertices, faces, where):
    """The 48 feature vertex ids of a neutral mesh, found on frontal renders of it.

    Parameters
    ----------
    vertices : (n, 3) float64
    faces : (m, 3) int
    where : str or Path
        The neutral mesh, for the error message.

    Returns
    -------
    (48,) int64
        Distinct vertex ids in :data:`talkmesh.core.features.FEATURE_NAMES` order.

    Raises
    ------
    InputError
        If no render shows a face the detector finds, or a point falls off the mesh.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    for orientation, rotation in ORIENTATIONS.items():
        view = FrontalView(vertices @ rotation.T, faces)
        points = view.detect(view.whole_camera())
        if points is None:
            continue
        left, top = points.min(axis=0)
        right, bottom = points.max(axis=0)
        camera = view.face_camera(view.whole_camera(), (left, top, right, bottom))
        points = view.detect(camera)
        if points is None:
            continue
        ids = view.nearest_visible_vertices(camera, points, where)
        log.info(f"{where}: 48 feature vertices found on a frontal render ({orientation})")
        return ids
    raise InputError(where, "no face was found on frontal renders of this neutral mesh (y up and z forward, or z up "
                            "and -y forward), and no feature vertices are given (meshes.feature_vertices, or "
                            f"{FEATURE_FILE} or {LANDMARK_FILE} beside the meshes)", GIVE_THEM)


class FrontalView:
    """Renders of one mesh seen from the front (+z of its camera-facing frame) and the way back to its vertices.

    Parameters
    ----------
    vertices : (n, 3) float64
        The mesh with the face towards +z and y up.
    faces : (m, 3) int64
    """

    def __init__(self, vertices, faces):
        self.faces = faces
        low, high = vertices.min(axis=0), vertices.max(axis=0)
        centre = 0.5 * (low + high)
        extent = max(high[0] - low[0], high[1] - low[1])
        self.distance = 0.5 * extent / np.tan(np.radians(FIELD_OF_VIEW_DEG) / 2) / 0.85 + (high[2] - centre[2])
        # camera frame: x right, y down, z into the scene; the mesh's front faces the camera
        self.camera_vertices = (vertices - centre) * [1.0, -1.0, -1.0] + [0.0, 0.0, self.distance]
        self.mesh_vertices = vertices
        self.normals = vertex_normals(self.camera_vertices, faces)
        self.face_part = connected_parts(len(vertices), faces)[faces[:, 0]]  # (m,) connected part of each triangle

    def whole_camera(self):
        """A camera that sees the whole mesh, its bounding box filling 85% of the image."""
        return Camera.default(RENDER_SIZE, RENDER_SIZE, FIELD_OF_VIEW_DEG)

    @staticmethod
    def face_camera(camera, box):
        """The same viewpoint zoomed so that a face box ``(left, top, right, bottom)`` fills :data:`FACE_FILL`."""
        left, top, right, bottom = box
        scale = FACE_FILL * RENDER_SIZE / max(right - left, bottom - top)
        centre = np.array([0.5 * (left + right), 0.5 * (top + bottom)])
        zoom = np.array([[scale, 0.0, (RENDER_SIZE - 1) / 2 - scale * centre[0]],
                         [0.0, scale, (RENDER_SIZE - 1) / 2 - scale * centre[1]], [0.0, 0.0, 1.0]])
        return Camera(K=zoom @ camera.K, size=camera.size)

    def detect(self, camera):
        """The detector's 48 points averaged over the lightings where it finds a face, or None. (48, 2) pixels"""
        gbuffer = rasterize(camera, self.camera_vertices, self.faces, supersample=SUPERSAMPLE)
        skin = [np.full((4, 4, 3), SKIN_BGR, np.float32)]
        found = []
        for lights in LIGHTINGS:
            image = shade(gbuffer, self.camera_vertices, self.faces, np.zeros((len(self.camera_vertices), 2)),
                          self.normals, np.zeros(len(self.faces), np.int32), skin, lights=lights, ambient=0.2)
            points = detect_face_points(image)
            if points is not None:
                found.append(points)
        return np.mean(found, axis=0) if found else None

    def nearest_visible_vertices(self, camera, points, where):
        """For each image point, the visible skin vertex nearest in 3D to the skin seen there; distinct ids.

        The skin is the connected part of the mesh most points fall on (a head's, not its eyeballs', lashes'
        or teeth's), drawn alone; the skin seen at a point is the front layer's sample nearest to it within
        :data:`NEAR_FRACTION` of the eye span, the front layer being the samples there no further than
        :data:`FRONT_FRACTION` of the eye span behind the nearest one (so a point on the dark line between
        closed lips, or just off the face's outline, takes the lips' or the cheek's skin, not the mouth's inside
        or the side of the head).

        Parameters
        ----------
        camera : Camera
        points : (48, 2) float64
            Pixels of ``camera``'s image.
        where : str or Path
            The mesh, for the error message.

        Returns
        -------
        (48,) int64
        """
        sampling = camera.scaled(SUPERSAMPLE)
        samples = (points + 0.5) * SUPERSAMPLE - 0.5  # in sub-pixels, centres at integers (Camera.scaled)
        whole = rasterize(camera, self.camera_vertices, self.faces, supersample=SUPERSAMPLE)
        height, width = whole.face_id.shape
        rows = np.clip(np.round(samples[:, 1]).astype(int), 0, height - 1)
        columns = np.clip(np.round(samples[:, 0]).astype(int), 0, width - 1)
        hits = whole.face_id[rows, columns]
        skin = np.bincount(self.face_part[hits[hits >= 0]], minlength=1).argmax()
        skin_faces = self.faces[self.face_part == skin]
        gbuffer = rasterize(camera, self.camera_vertices, skin_faces, supersample=SUPERSAMPLE)
        covered = gbuffer.face_id >= 0
        eye_span = np.linalg.norm(samples[EYE_OUTER_CORNERS[0]] - samples[EYE_OUTER_CORNERS[1]])
        reach = max(2, int(np.ceil(NEAR_FRACTION * eye_span)))
        depth = np.median(gbuffer.depth[covered])
        front_tolerance = FRONT_FRACTION * eye_span * depth / sampling.K[0, 0]  # the eye span's length at the face
        surface = np.zeros((len(points), 3))
        missing = []
        for point, (x, y) in enumerate(samples):
            top, left = max(rows[point] - reach, 0), max(columns[point] - reach, 0)
            window = (slice(top, rows[point] + reach + 1), slice(left, columns[point] + reach + 1))
            window_depth = np.where(covered[window], gbuffer.depth[window], np.inf)
            if not np.isfinite(window_depth).any():
                missing.append(FEATURE_NAMES[point])
                continue
            front_rows, front_columns = np.nonzero(window_depth <= window_depth.min() + front_tolerance)
            nearest = np.argmin((front_rows + top - y) ** 2 + (front_columns + left - x) ** 2)
            row, column = front_rows[nearest] + top, front_columns[nearest] + left
            corners = self.camera_vertices[skin_faces[gbuffer.face_id[row, column]]]
            surface[point] = gbuffer.barycentric[row, column].astype(np.float64) @ corners
        if missing:
            raise InputError(where, f"{', '.join(missing[:4])} fell off the mesh on its frontal render, where the "
                                    "face landmark detector put them", GIVE_THEM)
        visible = np.unique(skin_faces[np.unique(gbuffer.face_id[covered])])
        chosen = nearest_distinct(self.camera_vertices[visible], surface)
        return np.where(chosen >= 0, visible[chosen], -1)


def connected_parts(vertex_count, faces):
    """The connected part (0, 1, ...) each vertex belongs to, through the triangles' edges. (n,) int32"""
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    graph = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(vertex_count, vertex_count))
    return connected_components(graph, directed=False)[1]
