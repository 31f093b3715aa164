"""From tracked points to one mesh per frame: example-set preparation and MeshIK over a whole clip."""
from pathlib import Path

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from talkmesh.core.errors import InputError
from talkmesh.core.features import INNER_LIP_LOWER_MIDDLE, INNER_LIP_UPPER_MIDDLE, MOUTH_CORNERS, point_factors
from talkmesh.core.progress import Progress, log
from talkmesh.io.ply import write_ply
from talkmesh.io.records import read_npz, write_npz
from talkmesh.meshik.constraints import (
    FeatureMapping,
    PerspectiveHead,
    camera_matrix,
    estimate_field_of_view,
    remove_head_pose,
)
from talkmesh.meshik.examples import check_vertex_ids, load_examples, simplify_examples
from talkmesh.meshik.solver import MeshIK


def prepare_examples(source, feature_vertices_path, out_path, reference=None, simplify_to=None):
    """Load and check the example meshes, find their 48 feature vertices, optionally decimate them to one shared
    smaller connectivity, and write what MeshIK needs.

    Parameters
    ----------
    source : str, Path or sequence of str/Path
        A folder, a glob or a list of mesh files (``meshes.examples``).
    feature_vertices_path : str, Path or None
        The ``meshes.feature_vertices`` file; None takes ``feature_vertices.json`` or ``vertex_indices.json``
        beside the meshes, else finds them on the neutral mesh's render
        (:func:`talkmesh.meshik.feature_vertices.choose_feature_vertices`).
    out_path : str or Path
    reference : int, str or None
        The neutral example (``meshes.reference``).
    simplify_to : int, optional
        ``meshes.simplify_to``.

    Writes ``out_path`` (npz): ``names (k,)``, ``vertices (k, n, 3)``, ``faces (m, 3)``, ``reference``,
    ``handles (48,)`` (feature vertex ids in the written meshes) and ``source_ids (n,)`` (each vertex's id
    in the original meshes).
    """
    # the renderer and the face detector load only here, not for every reader of this module
    from talkmesh.meshik.feature_vertices import beside_meshes, choose_feature_vertices

    examples = load_examples(source, reference=reference)
    folder, neutral_path = beside_meshes(source, examples.names[examples.reference])
    handles, where = choose_feature_vertices(examples.neutral, examples.faces, folder, given=feature_vertices_path,
                                             neutral_path=neutral_path)
    source_ids = np.arange(examples.vertices.shape[1])
    if simplify_to is not None and simplify_to < examples.vertices.shape[1]:
        simplified = simplify_examples(examples, simplify_to, keep=handles)
        examples, handles, source_ids = simplified.examples, simplified.remap(handles), simplified.vertex_ids
    check_vertex_ids(handles, examples.vertices.shape[1], where)
    write_npz(out_path, {"names": np.array(examples.names), "vertices": examples.vertices, "faces": examples.faces,
                         "reference": np.int64(examples.reference), "handles": np.asarray(handles),
                         "source_ids": np.asarray(source_ids)})


def load_prepared(path):
    """The arrays :func:`prepare_examples` wrote, checked (a damaged file is stale, to be prepared again)."""
    return read_npz(path, "prepare the example meshes again")


def choose_neutral_frame(points, closed_fraction=0.05, rest_quantile=0.25):
    """The frame whose expression the neutral mesh stands for: the first, unless its lips are apart.

    A drive video may start mid-word (several GRID clips do); its first frame's open mouth would then be
    taken for the rest pose and every later opening measured from it. If the first frame's inner lips are
    apart by more than ``closed_fraction`` of the mouth width and by more than in a ``rest_quantile`` of the
    frames, the frame at that quantile of the opening is used: the mouth at rest, not the most closed frame,
    which is a pressed /m/ or a tracking slip. In low-resolution video the tracked inner lips stay a little
    apart at rest: on GRID speaker s1's corpus (360x288) their gap was 0.11 of the mouth width at silence,
    0.15 at /p b m/ and 0.22 at open vowels, and its most closed frame 0.04, so every silence was animated
    with the lips apart (the ICT mesh's inner gap 0.26 at silence against the neutral mesh's 0.08).

    Parameters
    ----------
    points : (T, 48, 2) float
        Tracked points (pixels, y down).

    Returns
    -------
    int
    """
    points = np.asarray(points, dtype=np.float64)
    opening = points[:, INNER_LIP_LOWER_MIDDLE, 1] - points[:, INNER_LIP_UPPER_MIDDLE, 1]
    width = np.linalg.norm(points[:, MOUTH_CORNERS[1]] - points[:, MOUTH_CORNERS[0]], axis=1)
    relative = np.abs(opening) / np.maximum(width, 1e-9)
    rest = np.quantile(relative, rest_quantile)
    if relative[0] <= max(closed_fraction, rest):
        return 0
    return int(np.argmin(np.abs(relative - rest)))


def animate(prepared, points, out_folder, space="linear", constraint_weight=None, depth="blend", smoothing=0.0,
            weight_bounds=None, point_weights=None, head_pose=False, field_of_view_deg=None, image_size=None,
            neutral_frame=0, where="the tracked points"):
    """Solve MeshIK for every frame of tracked points and write ``{frame:06d}.ply`` meshes.

    Parameters
    ----------
    prepared : dict
        From :func:`load_prepared`.
    points : (T, 48, 2) float64
        Tracked points in image pixels.
    out_folder : str, Path or None
        Where the meshes go; None writes none (the weights are all that is wanted).
    space : {"linear", "nonlinear"}
    constraint_weight, depth, smoothing, weight_bounds
        As for :class:`talkmesh.meshik.MeshIK`.
    point_weights : dict, optional
        Feature-point name (:data:`talkmesh.core.features.FEATURE_NAMES`) to a factor >= 0 on its handle's
        ``constraint_weight`` (MeshIK's ``handle_weights``); points not named keep 1, and 0 leaves a point's
        handle free. Needs soft handles.
    head_pose : bool
        The points still hold head motion: remove it with the neutral mesh's shape before mapping them.
    field_of_view_deg : float or "auto", optional
        The video camera's horizontal field of view, or "auto" to estimate it from the rigid points
        (:func:`talkmesh.meshik.constraints.estimate_field_of_view`, which finds none where the mesh is not the filmed
        face). With ``head_pose`` and a field of view, the head's pose is found in perspective
        (:class:`talkmesh.meshik.constraints.PerspectiveHead`) and each frame is solved twice: once with the handles'
        neutral depths, then with the depths the first solve gave, so that motion towards the camera is not
        taken for motion across it. Without one, an affine camera (:func:`talkmesh.meshik.constraints.remove_head_pose`).
    image_size : (int, int), optional
        The video's width and height, pixels; needed with ``field_of_view_deg``.
    neutral_frame : int or None
        The frame showing the neutral mesh's expression, where the mapping's ratios (and the head pose
        reference) are taken; None chooses it (:func:`choose_neutral_frame`).

    Returns
    -------
    (T, k) float64
        The example weights of each frame's solve.
    """
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 3 or points.shape[1:] != (48, 2) or not np.isfinite(points).all():
        raise InputError(where, f"must be finite (T, 48, 2) points, got {points.shape}", "track the video again",
                         stale=where)
    vertices, faces, handles = prepared["vertices"], prepared["faces"], prepared["handles"]
    reference = int(prepared["reference"])
    solved, solved_faces, solved_handles = _handle_components(len(vertices[0]), faces, handles)
    solver = MeshIK(list(vertices[:, solved]), solved_faces, solved_handles, reference=reference, space=space,
                    constraint_weight=constraint_weight, depth=depth, smoothing=smoothing,
                    weight_bounds=weight_bounds, handle_weights=point_factors(point_weights))
    offsets = vertices - vertices[reference]
    name = Path(where).parent.name if out_folder is None else Path(out_folder).parent.name  # the clip's, for logs
    if neutral_frame is None:
        neutral_frame = choose_neutral_frame(points)
        log.info(f"meshik {name}: frame {neutral_frame} taken as the neutral expression")
    neutral_handles = vertices[reference][handles]
    if head_pose and field_of_view_deg == "auto":
        field_of_view_deg = estimate_field_of_view(points, neutral_handles, image_size)
        log.info(f"meshik {name}: the camera's field of view "
                 + ("cannot be told from the rigid points (the mesh is not this face): an affine camera"
                    if field_of_view_deg is None else f"estimated at {field_of_view_deg:.1f} degrees"))
    perspective = None
    if head_pose and field_of_view_deg is not None:
        perspective = PerspectiveHead(points, neutral_handles, camera_matrix(field_of_view_deg, image_size),
                                      where=where)
    if perspective is not None:
        # head-frame x, y written like image points (y down), so that one mapping serves both cases
        def head_points(frame, handle_depths):
            return perspective.head_xy(frame, handle_depths) * [1.0, -1.0]

        mapping = FeatureMapping.from_neutral(head_points(neutral_frame, neutral_handles[:, 2]), neutral_handles)
    else:
        if head_pose:
            points = remove_head_pose(points, neutral_handles, reference=neutral_frame)
        mapping = FeatureMapping.from_neutral(points[neutral_frame], neutral_handles)
    if out_folder is not None:
        Path(out_folder).mkdir(parents=True, exist_ok=True)
    weights = []
    progress = Progress(f"meshik {name}", len(points))
    for frame, frame_points in enumerate(points):
        if perspective is None:
            solution = solver.solve(mapping.targets(frame_points))
        else:
            previous = solver.weights.copy()
            solution = solver.solve(mapping.targets(head_points(frame, neutral_handles[:, 2])))
            solver.reset(previous)  # the second pass starts, and is smoothed, from the previous frame too
            solution = solver.solve(mapping.targets(head_points(frame, solution[solved_handles, 2])))
        frame_weights = np.array(solver.weights, dtype=np.float64)
        if out_folder is not None:
            # parts no handle reaches (eyeballs, teeth, tongue) follow the example blend of the solved weights
            mesh = blend_examples(vertices[reference], offsets, frame_weights)
            mesh[solved] = solution
            write_ply(Path(out_folder) / f"{frame:06d}.ply", mesh, faces)
        weights.append(frame_weights)
        progress.update()
    progress.close()
    return np.array(weights)


def blend_examples(reference_mesh, offsets, weights):
    """The example meshes blended by MeshIK's example weights.

    Parameters
    ----------
    reference_mesh : (n, 3) float64
        The reference example.
    offsets : (k, n, 3) float64
        Every example minus the reference (the reference's own row zero, so its weight adds nothing); computed
        once by the caller, not per frame.
    weights : (k,) float64

    Returns
    -------
    (n, 3) float64
    """
    return reference_mesh + np.tensordot(weights, offsets, axes=1)


def _handle_components(vertex_count, faces, handles):
    """The vertices of the mesh's connected parts that hold a handle, and faces and handles renumbered to them.

    Returns
    -------
    vertices : (s,) int64
    faces : (f, 3) int64
    handles : (h,) int64
    """
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    graph = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(vertex_count, vertex_count))
    _, component = connected_components(graph, directed=False)
    keep = np.isin(component, component[handles])
    renumber = -np.ones(vertex_count, np.int64)
    renumber[keep] = np.arange(keep.sum())
    kept_faces = renumber[faces[keep[faces].all(axis=1)]]
    return np.flatnonzero(keep), kept_faces, renumber[handles]
