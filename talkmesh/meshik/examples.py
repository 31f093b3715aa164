"""Example-mesh sets: loading, validation, and simplification that keeps one shared connectivity.

MeshIK needs examples (expressions) that share one connectivity, a neutral reference without
zero-area triangles, and feature-vertex ids inside the mesh. Everything here checks that where the
meshes enter, so later stages can assume it.
"""
import glob
import json
import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from talkmesh.core.errors import InputError
from talkmesh.io.obj import read_obj
from talkmesh.io.ply import read_ply

log = logging.getLogger("talkmesh")

_READERS = {".obj": read_obj, ".ply": read_ply}

# A triangle whose area is below this fraction of the squared bounding-box diagonal counts as zero-area.
_DEGENERATE_AREA = 1e-12


@dataclass(frozen=True)
class ExampleSet:
    """Example meshes of one connectivity.

    Attributes
    ----------
    names : tuple of str
        One name per example (the file stem).
    vertices : (k, n, 3) float64
    faces : (m, 3) int64
    reference : int
        Index of the neutral example.
    """

    names: tuple
    vertices: np.ndarray
    faces: np.ndarray
    reference: int

    @property
    def neutral(self):
        """(n, 3) float64: the reference example's vertices."""
        return self.vertices[self.reference]


@dataclass(frozen=True)
class Simplification:
    """A simplified example set and where its vertices came from.

    Attributes
    ----------
    examples : ExampleSet
        The same examples on the decimated connectivity.
    vertex_ids : (n', ) int64
        For each kept vertex, its id in the input meshes.
    """

    examples: ExampleSet
    vertex_ids: np.ndarray

    def remap(self, ids, where="feature vertex ids"):
        """Translate input vertex ids into ids of the simplified meshes.

        Parameters
        ----------
        ids : (h,) int
            Vertex ids of the input meshes; each must have been kept (pass them as ``keep`` to
            `simplify_examples` to guarantee that).
        where : str
            What the ids are, for the error message.

        Returns
        -------
        (h,) int64
        """
        ids = np.asarray(ids, dtype=np.int64)
        new_id_of = np.full(int(self.vertex_ids.max()) + 1, -1, dtype=np.int64)
        new_id_of[self.vertex_ids] = np.arange(len(self.vertex_ids))
        inside = ids <= self.vertex_ids.max()
        new_ids = np.full(ids.shape, -1, dtype=np.int64)
        new_ids[inside] = new_id_of[ids[inside]]
        dropped = ids[new_ids < 0]
        if dropped.size:
            raise InputError(where, f"vertices {dropped[:10].tolist()} were removed by simplification",
                             "pass these ids as keep= to simplify_examples so decimation keeps them")
        return new_ids


def load_mesh(path):
    """Read an OBJ or PLY mesh, chosen by the file suffix.

    Returns
    -------
    vertices : (n, 3) float64
    faces : (m, 3) int64
    """
    path = Path(path)
    reader = _READERS.get(path.suffix.lower())
    if reader is None:
        raise InputError(path, f"has suffix {path.suffix!r}; meshes are read from .obj or .ply files",
                         "convert the mesh to OBJ or PLY")
    if not path.is_file():
        raise InputError(path, "does not exist", "check the path in meshes.examples")
    return reader(path)


def load_examples(source, reference=None):
    """Load example meshes that share one connectivity.

    Parameters
    ----------
    source : str, Path or sequence of str/Path
        A folder (every ``.obj`` and ``.ply`` in it), a glob pattern, or a list of mesh files.
    reference : int, str or None
        The neutral example: an index into the sorted files, a name (file stem) or a path. ``None`` picks
        the example whose name contains ``neutral`` when exactly one does, otherwise the first.

    Returns
    -------
    ExampleSet

    Raises
    ------
    InputError
        When nothing matches, an example differs from the reference in vertex count or faces, or the
        reference has zero-area triangles or vertices that belong to no face.
    """
    paths = _list_mesh_files(source)
    names = tuple(path.stem for path in paths)
    duplicates = sorted({name for name in names if names.count(name) > 1})
    if duplicates:
        raise InputError(source, f"two example files share the name {duplicates[0]!r}",
                         "give every example mesh a distinct file name")
    reference = _pick_reference(names, paths, reference)
    reference_vertices, faces = load_mesh(paths[reference])
    vertices = np.empty((len(paths), len(reference_vertices), 3))
    for index, path in enumerate(paths):
        example_vertices, example_faces = (reference_vertices, faces) if index == reference else load_mesh(path)
        _check_same_connectivity(path, example_vertices, example_faces, paths[reference], reference_vertices, faces)
        vertices[index] = example_vertices
    check_triangles(reference_vertices, faces, paths[reference])
    return ExampleSet(names=names, vertices=vertices, faces=faces, reference=reference)


def _list_mesh_files(source):
    if isinstance(source, (str, Path)):
        folder = Path(source)
        if folder.is_dir():
            paths = [path for path in folder.iterdir() if path.suffix.lower() in _READERS]
        else:
            paths = [Path(name) for name in glob.glob(str(source))]
    else:
        paths = [Path(path) for path in source]
    paths = sorted(paths)
    if not paths:
        raise InputError(source, "matches no .obj or .ply mesh",
                         "set meshes.examples to a folder or glob of example meshes")
    return paths


def _pick_reference(names, paths, reference):
    if reference is None:
        neutral = [index for index, name in enumerate(names) if "neutral" in name.lower()]
        return neutral[0] if len(neutral) == 1 else 0
    if isinstance(reference, (int, np.integer)) and not isinstance(reference, bool):
        if 0 <= reference < len(names):
            return int(reference)
        raise InputError("meshes.reference", f"index {reference} is outside the {len(names)} examples",
                         f"give an index from 0 to {len(names) - 1}, or a name")
    for index, (name, path) in enumerate(zip(names, paths)):
        if str(reference) in (name, str(path)) or Path(reference) == path:
            return index
    raise InputError("meshes.reference", f"{reference!r} is not one of the examples",
                     f"give one of {list(names)[:8]}{' ...' if len(names) > 8 else ''}")


def _check_same_connectivity(path, vertices, faces, reference_path, reference_vertices, reference_faces):
    fix = "export every example from the same base mesh, without splitting, merging or reordering vertices"
    if len(vertices) != len(reference_vertices):
        raise InputError(path, f"has {len(vertices)} vertices, the reference {reference_path.name} has "
                               f"{len(reference_vertices)}", fix)
    if faces.shape != reference_faces.shape:
        raise InputError(path, f"has {len(faces)} triangles, the reference {reference_path.name} has "
                               f"{len(reference_faces)}", fix)
    differing = np.flatnonzero((faces != reference_faces).any(axis=1))
    if differing.size:
        first = int(differing[0])
        raise InputError(path, f"{differing.size} triangles differ from the reference {reference_path.name}, the "
                               f"first is triangle {first}: {faces[first].tolist()} against "
                               f"{reference_faces[first].tolist()}", fix)


def check_triangles(vertices, faces, where):
    """Check that a mesh has no zero-area triangle and no vertex outside every triangle.

    Parameters
    ----------
    vertices : (n, 3) float64
    faces : (m, 3) int64
    where : str or Path
        The file or setting the mesh came from, for the error message.

    Raises
    ------
    InputError
    """
    if faces.ndim != 2 or faces.shape[1] != 3 or len(faces) == 0:
        raise InputError(where, f"needs a non-empty (m, 3) triangle list, got shape {faces.shape}",
                         "give a triangle (or polygon) mesh")
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise InputError(where, f"a triangle refers to a vertex outside 0..{len(vertices) - 1}",
                         "re-export the mesh")
    corners = vertices[faces]
    double_areas = np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1)
    diagonal = np.linalg.norm(np.ptp(vertices, axis=0))
    degenerate = np.flatnonzero(double_areas <= 2 * _DEGENERATE_AREA * diagonal ** 2)
    if degenerate.size:
        first = int(degenerate[0])
        raise InputError(where, f"{degenerate.size} triangles have zero area, the first is triangle {first} "
                                f"with vertices {faces[first].tolist()}",
                         "remove or repair them (MeshLab: Remove Zero Area Faces, Merge Close Vertices) "
                         "and re-export every example the same way")
    unused = np.setdiff1d(np.arange(len(vertices)), faces)
    if unused.size:
        raise InputError(where, f"{unused.size} vertices belong to no triangle, for example {unused[:5].tolist()}",
                         "remove unreferenced vertices from every example the same way")


def check_vertex_ids(ids, vertex_count, where):
    """Check feature- or handle-vertex ids: integers, distinct, inside the mesh.

    Parameters
    ----------
    ids : (h,) array_like of int
    vertex_count : int
    where : str or Path
        The file or setting the ids came from, for the error message.

    Returns
    -------
    (h,) int64
    """
    array = np.asarray(ids)
    if array.ndim != 1 or array.size == 0:
        raise InputError(where, f"needs a flat, non-empty list of vertex ids, got shape {array.shape}",
                         "give one vertex id per feature point")
    if array.dtype.kind not in "iu" and not (array.dtype.kind == "f" and np.all(array == np.round(array))):
        raise InputError(where, "vertex ids must be whole numbers", "give integer vertex ids")
    array = array.astype(np.int64)
    outside = array[(array < 0) | (array >= vertex_count)]
    if outside.size:
        raise InputError(where, f"vertex ids {outside[:5].tolist()} are outside the mesh's 0..{vertex_count - 1}",
                         "use ids of the example meshes' vertices (counting from 0)")
    distinct, counts = np.unique(array, return_counts=True)
    if (counts > 1).any():
        raise InputError(where, f"vertex id {int(distinct[counts > 1][0])} appears more than once",
                         "give each feature point its own vertex")
    return array


def read_vertex_ids(path, vertex_count):
    """Read vertex ids (for example the 48 feature vertices) from JSON and check them.

    The file holds a list of ids, or an object whose ``vertices`` key does (as the demo rig's
    ``feature_vertices.json``, which also names them).

    Returns
    -------
    (h,) int64
    """
    try:
        ids = json.loads(Path(path).read_text())
    except (OSError, ValueError) as error:
        raise InputError(path, f"cannot be read as JSON ({error})", "give a JSON list of vertex ids") from None
    if isinstance(ids, dict) and "vertices" in ids:
        ids = ids["vertices"]
    if not isinstance(ids, list) or not all(isinstance(value, int) and not isinstance(value, bool) for value in ids):
        raise InputError(path, "is not a JSON list of integers", "write the ids as [12, 345, ...]")
    return check_vertex_ids(ids, vertex_count, path)


def simplify_examples(example_set, target_vertices, keep=()):
    """Decimate the reference mesh and apply the same vertex subset and triangles to every example.

    Quadric edge collapse without optimal placement (pymeshlab) moves each surviving vertex onto an
    input vertex, so the kept vertices are found by exact coordinate match and the decimated triangles
    hold for every example. The boundary is preserved, and the triangles around ``keep`` vertices are
    left out of the decimation so that those vertices survive.

    Vertices that share one position in the reference (the ICT Face Model's eyelash, lacrimal and occlusion
    layers touch its lids at 123 such places, and 115 of them come apart in some expression) are not merged:
    the decimation sees them moved apart by a step far below any edge (:func:`tell_duplicates_apart`), so each
    keeps its own triangles and every example its own motion, and the match back finds each one.

    Parameters
    ----------
    example_set : ExampleSet
    target_vertices : int
        Wanted vertex count (the result is within a few vertices of it).
    keep : (h,) int, optional
        Input vertex ids that must survive, such as feature vertices.

    Returns
    -------
    Simplification
        ``remap(keep)`` gives the kept ids in the simplified meshes.
    """
    import pymeshlab  # heavy import, only needed here

    reference_vertices, faces = example_set.neutral, example_set.faces
    keep = check_vertex_ids(keep, len(reference_vertices), "simplify_examples(keep)") if len(keep) else \
        np.empty(0, dtype=np.int64)
    target_vertices = int(target_vertices)
    if target_vertices >= len(reference_vertices):
        return Simplification(example_set, np.arange(len(reference_vertices)))
    unlocked = ~np.isin(faces, keep).any(axis=1)
    mesh_set = pymeshlab.MeshSet()
    told_apart = tell_duplicates_apart(reference_vertices)
    mesh_set.add_mesh(pymeshlab.Mesh(vertex_matrix=told_apart, face_matrix=faces.astype(np.int32),
                                     f_scalar_array=unlocked.astype(np.float64)))
    mesh_set.compute_selection_by_condition_per_face(condselect="fq > 0.5")
    # The face target applies to the selected (unlocked) triangles; the locked ones stay as they are.
    mesh_set.meshing_decimation_quadric_edge_collapse(
        targetfacenum=max(_face_count_for(faces, target_vertices) - int((~unlocked).sum()), 1),
        preserveboundary=True, preservenormal=True, preservetopology=True, optimalplacement=False,
        planarquadric=True, selected=True, autoclean=True)
    decimated = mesh_set.current_mesh()
    vertex_ids = _match_vertices(told_apart, decimated.vertex_matrix())
    new_id_of = np.full(len(reference_vertices), -1, dtype=np.int64)
    new_id_of[vertex_ids] = np.arange(len(vertex_ids))
    if (new_id_of[keep] < 0).any():
        raise RuntimeError("quadric decimation removed a locked vertex; pymeshlab's 'selected' mode changed")
    new_faces = np.asarray(decimated.face_matrix(), dtype=np.int64)
    new_vertices = example_set.vertices[:, vertex_ids]
    check_triangles(new_vertices[example_set.reference], new_faces, "meshes.simplify_to")
    if len(vertex_ids) > 1.05 * target_vertices:
        log.warning(f"simplification stopped at {len(vertex_ids)} vertices (asked for {target_vertices}): "
                    "the boundary and the neighbourhoods of kept vertices are not decimated")
    simplified = ExampleSet(names=example_set.names, vertices=new_vertices, faces=new_faces,
                            reference=example_set.reference)
    return Simplification(simplified, vertex_ids)


def _face_count_for(faces, vertex_count):
    """Triangle count of a mesh with ``vertex_count`` vertices, the same boundary and Euler characteristic.

    From V - E + F = chi and 3F = 2E - B (B boundary edges, kept by the decimation): F = 2(V - chi) - B.
    """
    edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    unique_edges, uses = np.unique(edges, axis=0, return_counts=True)
    boundary_edges = int((uses == 1).sum())
    euler_characteristic = len(np.unique(faces)) - len(unique_edges) + len(faces)
    return 2 * (vertex_count - euler_characteristic) - boundary_edges


def tell_duplicates_apart(vertices, step=1e-9):
    """A copy of the vertices in which those sharing one position are moved apart, the others left as they are.

    The second vertex at a position moves by ``step`` times the bounding-box diagonal along one fixed direction,
    the third by twice that, and so on: on the ICT Face Model (a 47.5 cm diagonal) 5e-8 cm, 10^5 times below its
    shortest edge (5.8e-3 cm) and 10^7 times above float64 rounding there.

    Parameters
    ----------
    vertices : (n, 3) float64

    Returns
    -------
    (n, 3) float64
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    _, group, counts = np.unique(vertices, axis=0, return_inverse=True, return_counts=True)
    group = group.ravel()
    if (counts == 1).all():
        return vertices.copy()
    order = np.argsort(group, kind="stable")
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    rank = np.empty(len(vertices), dtype=np.int64)
    rank[order] = np.arange(len(vertices)) - starts[group[order]]
    direction = np.array([3.0, 2.0, 1.0]) / np.sqrt(14.0)
    diagonal = np.linalg.norm(np.ptp(vertices, axis=0))
    return vertices + (rank * step * diagonal)[:, None] * direction


def _match_vertices(input_vertices, output_vertices):
    """Input id of every output vertex, by exact coordinate match.

    Returns
    -------
    (n', ) int64
    """
    distances, ids = cKDTree(input_vertices).query(output_vertices, k=2)
    if distances[:, 0].max() > 0:
        raise RuntimeError("decimation moved a vertex off the input vertices; optimalplacement must be False")
    if (distances[:, 1] == 0).any():
        raise RuntimeError("two input vertices share a position; simplify_examples tells them apart first")
    return ids[:, 0].astype(np.int64)
