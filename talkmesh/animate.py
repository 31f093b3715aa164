"""From tracked points to one mesh per frame: example-set preparation and MeshIK over a whole clip."""
from pathlib import Path

import numpy as np

from talkmesh.constraints import FeatureMapping
from talkmesh.errors import InputError
from talkmesh.io.ply import write_ply
from talkmesh.io.records import write_npz
from talkmesh.meshes import check_vertex_ids, load_examples, read_vertex_ids, simplify_examples
from talkmesh.meshik import MeshIK
from talkmesh.progress import Progress


def prepare_examples(source, feature_vertices_path, out_path, reference=None, simplify_to=None):
    """Load and check the example meshes, optionally decimate them to one shared smaller connectivity,
    and write what MeshIK needs.

    Writes ``out_path`` (npz): ``names (k,)``, ``vertices (k, n, 3)``, ``faces (m, 3)``, ``reference``,
    ``handles (48,)`` (feature vertex ids in the written meshes) and ``source_ids (n,)`` (each vertex's id
    in the original meshes).
    """
    examples = load_examples(source, reference=reference)
    handles = read_vertex_ids(feature_vertices_path, examples.vertices.shape[1])
    if len(handles) != 48:
        raise InputError(feature_vertices_path, f"has {len(handles)} vertex ids, tracking gives 48 points",
                         "list the 48 feature vertices in tracking-point order (talkmesh/features.py)")
    source_ids = np.arange(examples.vertices.shape[1])
    if simplify_to is not None and simplify_to < examples.vertices.shape[1]:
        simplified = simplify_examples(examples, simplify_to, keep=handles)
        examples, handles, source_ids = simplified.examples, simplified.remap(handles), simplified.vertex_ids
    check_vertex_ids(handles, examples.vertices.shape[1], feature_vertices_path)
    write_npz(out_path, {"names": np.array(examples.names), "vertices": examples.vertices, "faces": examples.faces,
                         "reference": np.int64(examples.reference), "handles": np.asarray(handles),
                         "source_ids": np.asarray(source_ids)})


def load_prepared(path):
    with np.load(path) as data:
        return {key: data[key] for key in data.files}


def animate(prepared, points, out_folder, space="nonlinear", depth="blend", smoothing=0.0, where="the tracked points"):
    """Solve MeshIK for every frame of tracked points and write ``{frame:06d}.ply`` meshes.

    Parameters
    ----------
    prepared : dict
        From :func:`load_prepared`.
    points : (T, 48, 2) float64
        Tracked points in image pixels; frame 0 is taken as the neutral expression.
    out_folder : str or Path
    space : {"linear", "nonlinear"}
    depth, smoothing
        As for :class:`talkmesh.meshik.MeshIK`.

    Returns
    -------
    (T, k) float64
        The example weights of each frame's solve.
    """
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 3 or points.shape[1:] != (48, 2) or not np.isfinite(points).all():
        raise InputError(where, f"must be finite (T, 48, 2) points, got {points.shape}", "rerun the track rule")
    vertices, faces, handles = prepared["vertices"], prepared["faces"], prepared["handles"]
    reference = int(prepared["reference"])
    solver = MeshIK(list(vertices), faces, handles, reference=reference, space=space, depth=depth,
                    smoothing=smoothing)
    mapping = FeatureMapping.from_neutral(points[0], vertices[reference][handles])
    out_folder = Path(out_folder)
    out_folder.mkdir(parents=True, exist_ok=True)
    weights = []
    progress = Progress(f"meshik {out_folder.parent.name}", len(points))
    for frame, frame_points in enumerate(points):
        mesh = solver.solve(mapping.targets(frame_points))
        write_ply(out_folder / f"{frame:06d}.ply", mesh, faces)
        weights.append(np.array(solver.weights, dtype=np.float64))
        progress.update()
    progress.close()
    return np.array(weights)
