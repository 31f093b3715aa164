"""Geometry shared by the stages: vertex normals of a triangle mesh.
"""
import numpy as np

from talkmesh.core.errors import InputError


def vertex_normals(vertices, faces):
    """Area-weighted unit vertex normals, oriented by the right-hand rule of each triangle's winding.

    Parameters
    ----------
    vertices : (n, 3) float64
    faces : (m, 3) int

    Returns
    -------
    (n, 3) float64
        Unit normals; zero for vertices in no triangle of non-zero area.
    """
    vertices = _as_array(vertices, np.float64, 3, "vertices")
    faces = _as_faces(faces, len(vertices))
    first, second, third = vertices[faces[:, 0]], vertices[faces[:, 1]], vertices[faces[:, 2]]
    a, b = second - first, third - first
    # The cross product's length is twice the triangle area, which gives the area weighting for free.
    cross = np.column_stack([a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1], a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
                             a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]])
    # Summed corner by corner in triangle order (bincount adds in input order), as a loop over the triangles would:
    # the same normals to the bit as the numba kernel this replaced, without numba's 0.4 s import.
    corners = faces.ravel()
    normals = np.column_stack([np.bincount(corners, weights=np.repeat(cross[:, axis], 3), minlength=len(vertices))
                               for axis in range(3)])
    length = np.sqrt(normals[:, 0] ** 2 + normals[:, 1] ** 2 + normals[:, 2] ** 2)
    covered = length > 0.0
    normals[covered] /= length[covered, None]
    return normals


def _as_array(values, dtype, columns, name, rows=None):
    array = np.ascontiguousarray(values, dtype=dtype)
    if array.ndim != 2 or array.shape[1] != columns or (rows is not None and len(array) != rows):
        expected = f"({rows if rows is not None else 'n'}, {columns})"
        raise InputError(f"render input {name}", f"has shape {array.shape}, expected {expected}",
                         f"give one row of {columns} values per vertex")
    return array


def _as_faces(faces, vertex_count):
    faces = np.ascontiguousarray(faces, dtype=np.int32)
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise InputError("render input faces", f"has shape {faces.shape}, expected (m, 3)",
                         "give three vertex indices per triangle")
    if faces.size and (faces.min() < 0 or faces.max() >= vertex_count):
        raise InputError("render input faces", f"indexes outside the {vertex_count} vertices",
                         "use vertex indices from 0 to n - 1")
    return faces
