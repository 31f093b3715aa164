"""Wavefront OBJ meshes: vertex positions and polygon faces.

Vertices are kept in the file's own ``v`` order and never split at UV or normal seams, so meshes exported
from one base mesh keep their vertex correspondence. Texture and normal indices (``f a/b/c``) are read
past, and polygons are split into triangle fans.
"""
from pathlib import Path

import numpy as np

from talkmesh.core.errors import InputError
from talkmesh.io.atomic import atomic_path
from talkmesh.io.ply import fan_triangles

# Statements of the OBJ specification that carry nothing talkmesh reads; any other keyword means the
# file is not an OBJ mesh.
_IGNORED_STATEMENTS = frozenset(
    "vt vn vp l p g o s mg mtllib usemtl usemap maplib lod bevel c_interp d_interp shadow_obj trace_obj "
    "ctech stech cstype deg bmat step curv curv2 surf parm trim hole scrv sp end con call csh".split())

_REEXPORT = "re-export the mesh as a Wavefront OBJ"


def read_obj(path):
    """Read an OBJ mesh.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    vertices : (n, 3) float64
        In the order of the file's ``v`` lines; extra values on a ``v`` line (w, colours) are ignored.
    faces : (m, 3) int64
        Zero-based vertex ids; polygons split into triangle fans in file order.

    Raises
    ------
    InputError
        If the file is not text, has a statement that is not OBJ, a coordinate that is not a finite number,
        or a face index that is zero, not an integer or out of range.
    """
    try:
        text = Path(path).read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise InputError(path, "is not a text file, so not an OBJ mesh",
                         "give a Wavefront OBJ mesh, or a PLY with the .ply suffix") from None
    vertex_rows, corner_words, corner_counts, face_lines, vertices_before = [], [], [], [], []
    for number, line in enumerate(text.splitlines(), start=1):
        words = line.split()
        if not words or words[0].startswith("#"):
            continue
        keyword = words[0]
        if keyword == "v":
            if len(words) < 4:
                raise InputError(path, f"line {number}: a vertex needs x, y and z, got {line.strip()!r}", _REEXPORT)
            vertex_rows.append(words[1:4])
        elif keyword == "f":
            corner_words += words[1:]
            corner_counts.append(len(words) - 1)
            face_lines.append(number)
            vertices_before.append(len(vertex_rows))
        elif keyword not in _IGNORED_STATEMENTS:
            raise InputError(path, f"line {number} starts with {keyword[:20]!r}, which is not an OBJ statement",
                             "give a Wavefront OBJ mesh (or a PLY with the .ply suffix)")
    if not vertex_rows:
        raise InputError(path, "has no vertex ('v') lines, so it is not an OBJ mesh", _REEXPORT)
    try:
        vertices = np.array(vertex_rows, dtype=np.float64)
    except ValueError:
        raise InputError(path, "a vertex coordinate is not a number", _REEXPORT) from None
    if not np.isfinite(vertices).all():
        row = int(np.flatnonzero(~np.isfinite(vertices).all(axis=1))[0])
        raise InputError(path, f"vertex {row} has a NaN or infinite coordinate", _REEXPORT)
    counts = np.asarray(corner_counts, np.int64)
    corners = _face_corners(path, corner_words, counts, np.asarray(face_lines), np.asarray(vertices_before))
    return vertices, fan_triangles(path, corners, counts, len(vertices))


def _face_corners(path, words, counts, lines, vertices_before):
    """Zero-based vertex ids of every ``f`` corner (``a``, ``a/b``, ``a//c`` or ``a/b/c``; negative is relative to
    the vertices defined before its line). words (c,) str; counts, lines, vertices_before (f,) per face line."""
    indices = [word.split("/", 1)[0] for word in words]
    corner_line = np.repeat(np.arange(len(counts)), counts)
    try:
        raw = np.array(indices, dtype=np.int64).reshape(-1)
    except ValueError:
        bad = next(i for i, index in enumerate(indices) if not index.lstrip("+-").isdigit())
        raise InputError(path, f"line {lines[corner_line[bad]]}: face corner {words[bad][:20]!r} is not a vertex "
                               "index", _REEXPORT) from None
    before = vertices_before[corner_line]
    corners = np.where(raw > 0, raw - 1, before + raw)
    wrong = (raw == 0) | (corners < 0)
    if wrong.any():
        bad = int(np.flatnonzero(wrong)[0])
        raise InputError(path, f"line {lines[corner_line[bad]]}: face index {raw[bad]} refers to no vertex "
                               f"({before[bad]} vertices defined so far; OBJ indices start at 1)", _REEXPORT)
    return corners


def write_obj(path, vertices, faces):
    """Write a triangle mesh as OBJ, atomically, with coordinates at full float64 precision.

    Parameters
    ----------
    path : str or Path
    vertices : (n, 3) float
    faces : (m, 3) int
        Zero-based vertex ids.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    if vertices.ndim != 2 or vertices.shape[1] != 3 or not np.isfinite(vertices).all():
        raise ValueError(f"{path}: vertices must be a finite (n, 3) array, got shape {vertices.shape}")
    if faces.ndim != 2 or faces.shape[1] != 3 or (faces.size and (faces.min() < 0 or faces.max() >= len(vertices))):
        raise ValueError(f"{path}: faces must be an (m, 3) array of vertex ids below {len(vertices)}")
    with atomic_path(path) as temporary, open(temporary, "w", encoding="ascii") as stream:
        stream.write("# written by talkmesh\n")
        np.savetxt(stream, vertices, fmt="v %.17g %.17g %.17g")
        np.savetxt(stream, faces + 1, fmt="f %d %d %d")
