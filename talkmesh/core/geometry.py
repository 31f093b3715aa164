"""Geometry shared by the stages: vertex normals of a triangle mesh.
"""
import numpy as np
from numba import njit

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
    return _vertex_normals_kernel(vertices, _as_faces(faces, len(vertices)))


@njit(cache=True)
def _vertex_normals_kernel(vertices, faces):
    normals = np.zeros_like(vertices)
    for t in range(faces.shape[0]):
        i0, i1, i2 = faces[t, 0], faces[t, 1], faces[t, 2]
        ax, ay, az = vertices[i1, 0] - vertices[i0, 0], vertices[i1, 1] - vertices[i0, 1], vertices[i1, 2] - vertices[i0, 2]
        bx, by, bz = vertices[i2, 0] - vertices[i0, 0], vertices[i2, 1] - vertices[i0, 1], vertices[i2, 2] - vertices[i0, 2]
        # The cross product's length is twice the triangle area, which gives the area weighting for free.
        nx, ny, nz = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
        for vertex in (i0, i1, i2):
            normals[vertex, 0] += nx
            normals[vertex, 1] += ny
            normals[vertex, 2] += nz
    for vertex in range(normals.shape[0]):
        length = np.sqrt(normals[vertex, 0] ** 2 + normals[vertex, 1] ** 2 + normals[vertex, 2] ** 2)
        if length > 0.0:
            normals[vertex] /= length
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
