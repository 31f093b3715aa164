"""Stanford PLY meshes: binary little-endian writer, ASCII and binary reader.

Only what talkmesh needs: vertex positions (float32 or float64 properties ``x y z``), optional
per-vertex colours, and polygon faces (triangulated on read as a fan, vertex order kept).
"""
import re
import sys

import numpy as np

from talkmesh.core.errors import InputError
from talkmesh.io.atomic import atomic_path

_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}


def write_ply(path, vertices, faces, colors=None):
    """Write a triangle mesh as binary little-endian PLY.

    Parameters
    ----------
    path : str or Path
    vertices : (n, 3) float
        Stored as float32 (what DCC tools expect).
    faces : (m, 3) int
    colors : (n, 3) uint8, optional
        Per-vertex RGB.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    if vertices.ndim != 2 or vertices.shape[1] != 3 or not np.isfinite(vertices).all():
        raise ValueError(f"{path}: vertices must be a finite (n, 3) array, got shape {vertices.shape}")
    fields = [("x", "<f4"), ("y", "<f4"), ("z", "<f4")]
    header = ["ply", "format binary_little_endian 1.0", "comment written by talkmesh",
              f"element vertex {len(vertices)}", "property float x", "property float y", "property float z"]
    if colors is not None:
        fields += [("red", "u1"), ("green", "u1"), ("blue", "u1")]
        header += ["property uchar red", "property uchar green", "property uchar blue"]
    header += [f"element face {len(faces)}", "property list uchar int vertex_indices", "end_header"]
    vertex_table = np.empty(len(vertices), dtype=fields)
    for axis, name in enumerate("xyz"):
        vertex_table[name] = vertices[:, axis]
    if colors is not None:
        colors = np.asarray(colors, dtype=np.uint8)
        for axis, name in enumerate(("red", "green", "blue")):
            vertex_table[name] = colors[:, axis]
    face_table = np.empty(len(faces), dtype=[("count", "u1"), ("index", "<i4", (3,))])
    face_table["count"] = 3
    face_table["index"] = faces
    with atomic_path(path) as temporary, open(temporary, "wb") as stream:
        stream.write(("\n".join(header) + "\n").encode("ascii"))
        stream.write(vertex_table.tobytes())
        stream.write(face_table.tobytes())


def _parse_header(path, stream):
    first = stream.readline()
    if first.strip() != b"ply":
        raise InputError(path, "is not a PLY file (it does not start with 'ply')",
                         "give a PLY mesh, or an OBJ with the .obj suffix")
    fmt, elements = None, []
    while True:
        line = stream.readline()
        if not line:
            raise InputError(path, "PLY header has no end_header line", "re-export the mesh")
        try:
            words = line.decode("ascii").split()
        except UnicodeDecodeError:
            raise InputError(path, "PLY header is not ASCII text", "re-export the mesh") from None
        if not words or words[0] in ("comment", "obj_info"):
            continue
        if words[0] == "end_header":
            return fmt, elements
        if words[0] == "format" and len(words) >= 2:
            fmt = words[1]
        elif words[0] == "element" and len(words) == 3 and re.fullmatch(r"\d+", words[2]):
            elements.append({"name": words[1], "count": int(words[2]), "properties": []})
        elif words[0] == "property" and elements:
            if len(words) == 5 and words[1] == "list":
                if words[2] not in _PLY_TYPES or words[3] not in _PLY_TYPES:
                    raise InputError(path, f"unknown PLY list type in '{line.strip().decode()}'", "re-export the mesh")
                elements[-1]["properties"].append((words[4], "list", words[2], words[3]))
            elif len(words) == 3 and words[1] in _PLY_TYPES:
                elements[-1]["properties"].append((words[2], words[1]))
            else:
                raise InputError(path, f"cannot read PLY property '{line.strip().decode()}'", "re-export the mesh")
        else:
            raise InputError(path, f"cannot read PLY header line '{line.strip().decode(errors='replace')}'",
                             "re-export the mesh")


def read_ply(path):
    """Read a PLY mesh.

    Returns
    -------
    vertices : (n, 3) float64
    faces : (m, 3) int64
        Polygons split into triangle fans, in file order.
    """
    with open(path, "rb") as stream:
        fmt, elements = _parse_header(path, stream)
        body = stream.read()
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise InputError(path, f"unknown PLY format {fmt!r}", "write ascii or binary_little_endian PLY")
    order = "<" if fmt == "binary_little_endian" else ">"
    tokens = body.split() if fmt == "ascii" else None
    cursor = 0
    vertices, polygons = None, []
    for element in elements:
        names = [prop[0] for prop in element["properties"]]
        has_list = any(len(prop) == 4 for prop in element["properties"])
        triangles = _binary_triangles(body, cursor, element, order) if fmt != "ascii" else None
        if triangles is not None:  # the common case, one numpy view instead of a loop over faces
            polygons, cursor = triangles
            continue
        if fmt != "ascii" and not has_list:
            dtype = np.dtype([(prop[0], order + _PLY_TYPES[prop[1]]) for prop in element["properties"]])
            size = dtype.itemsize * element["count"]
            if cursor + size > len(body):
                raise InputError(path, f"PLY file is truncated in element '{element['name']}'", "re-export the mesh")
            table = np.frombuffer(body, dtype=dtype, count=element["count"], offset=cursor)
            cursor += size
            columns = {name: table[name].astype(np.float64) for name in names}
        else:
            columns, lists = {name: [] for name in names}, []
            for _ in range(element["count"]):
                for prop in element["properties"]:
                    if len(prop) == 4:
                        count, cursor = _read_scalar(path, body, tokens, cursor, prop[2], order)
                        count = int(count)
                        if count < 0 or count > 1_000_000:
                            raise InputError(path, "PLY face has an impossible vertex count", "re-export the mesh")
                        items = []
                        for _ in range(count):
                            value, cursor = _read_scalar(path, body, tokens, cursor, prop[3], order)
                            items.append(int(value))
                        lists.append(items)
                    else:
                        value, cursor = _read_scalar(path, body, tokens, cursor, prop[1], order)
                        columns[prop[0]].append(value)
            columns = {name: np.asarray(values, dtype=np.float64) for name, values in columns.items() if values}
            if element["name"] == "face":
                polygons = lists
        if element["name"] == "vertex":
            if not {"x", "y", "z"} <= set(columns):
                raise InputError(path, "PLY vertices have no x, y, z properties", "re-export the mesh")
            vertices = np.stack([columns["x"], columns["y"], columns["z"]], axis=1)
    if vertices is None:
        raise InputError(path, "PLY file has no vertex element", "re-export the mesh")
    faces = _checked_triangles(path, polygons, len(vertices)) if isinstance(polygons, np.ndarray) else \
        triangulate_polygons(path, polygons, len(vertices))
    if not np.isfinite(vertices).all():
        raise InputError(path, "mesh has NaN or infinite vertex coordinates", "re-export the mesh")
    return vertices, faces


def _binary_triangles(body, cursor, element, order):
    """A binary face element whose polygons are all triangles, read at once: ((m, 3) ids, new cursor), or None."""
    properties = element["properties"]
    if element["name"] != "face" or len(properties) != 1 or len(properties[0]) != 4:
        return None
    _, _, count_type, index_type = properties[0]
    dtype = np.dtype([("count", order + _PLY_TYPES[count_type]), ("index", order + _PLY_TYPES[index_type], (3,))])
    size = dtype.itemsize * element["count"]
    if cursor + size > len(body):
        return None
    table = np.frombuffer(body, dtype=dtype, count=element["count"], offset=cursor)
    if not (table["count"] == 3).all():
        return None
    return table["index"].astype(np.int64), cursor + size


def _read_scalar(path, body, tokens, cursor, type_name, order):
    if tokens is not None:
        if cursor >= len(tokens):
            raise InputError(path, "PLY file is truncated", "re-export the mesh")
        try:
            return float(tokens[cursor]), cursor + 1
        except ValueError:
            raise InputError(path, f"PLY value {tokens[cursor][:20]!r} is not a number", "re-export the mesh") from None
    dtype = np.dtype(order + _PLY_TYPES[type_name])
    if cursor + dtype.itemsize > len(body):
        raise InputError(path, "PLY file is truncated", "re-export the mesh")
    return np.frombuffer(body, dtype=dtype, count=1, offset=cursor)[0].item(), cursor + dtype.itemsize


def _checked_triangles(path, faces, vertex_count):
    if faces.size and (faces.min() < 0 or faces.max() >= vertex_count):
        raise InputError(path, f"a face refers to vertex {int(faces.max())}, but the mesh has {vertex_count} vertices", "re-export the mesh")
    return faces


def triangulate_polygons(path, polygons, vertex_count):
    """Split polygons (lists of vertex ids) into triangle fans, checking the ids.

    Returns
    -------
    (m, 3) int64
    """
    counts = np.fromiter((len(polygon) for polygon in polygons), np.int64, len(polygons))
    corners = np.fromiter((index for polygon in polygons for index in polygon), np.int64, int(counts.sum()))
    return fan_triangles(path, corners, counts, vertex_count)


def fan_triangles(path, corners, counts, vertex_count):
    """Polygons given as their corners end to end, split into triangle fans in order, the ids checked.

    Parameters
    ----------
    corners : (c,) int
        Vertex ids of every polygon's corners, one polygon after another.
    counts : (p,) int
        Corners of each polygon.

    Returns
    -------
    (m, 3) int64
        ``m = sum(counts - 2)``: polygon ``[a, b, c, d]`` gives ``(a, b, c), (a, c, d)``.
    """
    corners, counts = np.asarray(corners, np.int64), np.asarray(counts, np.int64)
    if (counts < 3).any():
        raise InputError(path, f"a face has {int(counts[counts < 3][0])} vertices",
                         "remove faces with fewer than 3 vertices")
    fans = counts - 2
    polygon = np.repeat(np.arange(len(counts)), fans)
    first = (np.cumsum(counts) - counts)[polygon]
    step = np.arange(int(fans.sum())) - np.repeat(np.cumsum(fans) - fans, fans) + 1
    faces = np.stack([corners[first], corners[first + step], corners[first + step + 1]], axis=1).reshape(-1, 3)
    if faces.size and (faces.min() < 0 or faces.max() >= vertex_count):
        raise InputError(path, f"a face refers to vertex {int(faces.max())}, but the mesh has {vertex_count} vertices", "re-export the mesh")
    return faces


if sys.byteorder != "little":  # the writer assumes it; numpy handles the reader
    raise ImportError("talkmesh.io.ply writes little-endian PLY on little-endian machines only")
