"""OBJ reading and writing: polygon forms, index styles, round trip, and the errors users meet."""
import numpy as np
import pytest

from talkmesh.core.errors import InputError
from talkmesh.io.obj import read_obj, write_obj


def write_text(tmp_path, text, name="mesh.obj"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_read_obj_splits_quads_into_fans_and_keeps_vertex_order(tmp_path):
    path = write_text(tmp_path, "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nf 1 2 3 4\nf 2 5 3\n")
    vertices, faces = read_obj(path)
    assert vertices.dtype == np.float64 and vertices.shape == (5, 3)
    np.testing.assert_array_equal(vertices[4], [2, 0, 0])
    np.testing.assert_array_equal(faces, [[0, 1, 2], [0, 2, 3], [1, 4, 2]])
    assert faces.dtype == np.int64


def test_read_obj_resolves_negative_indices_relative_to_vertices_so_far(tmp_path):
    path = write_text(tmp_path, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\nv 1 1 0\nf -3 -1 -2\n")
    _, faces = read_obj(path)
    np.testing.assert_array_equal(faces, [[0, 1, 2], [1, 3, 2]])


def test_read_obj_ignores_texture_and_normal_indices_and_never_splits_seams(tmp_path):
    text = ("mtllib a.mtl\no head\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
            "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvt 0.5 0.5\nvn 0 0 1\nusemtl skin\ns 1\n"
            "f 1/1/1 2/2/1 3/3/1\nf 1/5/1 3/3/1 4/4/1\nf 1//1 2//1 4//1\nf 2/2 3/3 4/4\n")
    vertices, faces = read_obj(write_text(tmp_path, text))
    assert len(vertices) == 4  # vertex 1 has two texture coordinates but stays one vertex
    np.testing.assert_array_equal(faces, [[0, 1, 2], [0, 2, 3], [0, 1, 3], [1, 2, 3]])


def test_write_then_read_obj_round_trips_exactly(tmp_path):
    rng = np.random.default_rng(1)
    vertices = rng.normal(size=(50, 3))
    faces = rng.integers(0, 50, size=(80, 3))
    write_obj(tmp_path / "out" / "mesh.obj", vertices, faces)
    read_vertices, read_faces = read_obj(tmp_path / "out" / "mesh.obj")
    np.testing.assert_array_equal(read_vertices, vertices)
    np.testing.assert_array_equal(read_faces, faces)
    assert [path.name for path in (tmp_path / "out").iterdir()] == ["mesh.obj"]  # no temporary left


@pytest.mark.parametrize("text, message", [
    ("ply\nformat ascii 1.0\nelement vertex 3\n", "not an OBJ statement"),
    ("# only a comment\n", "no vertex"),
    ("v 0 0 0\nv 1 0 nan\nv 0 1 0\nf 1 2 3\n", "vertex 1 has a NaN"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", "refers to vertex 3, but the mesh has 3 vertices"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", "face index 0"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf -1 -2 -4\n", "face index -4"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x\n", "not a vertex index"),
    ("v 0 0\n", "needs x, y and z"),
    ("v 0 zero 0\nv 1 0 0\nv 0 1 0\n", "not a number"),
    ("v 0 0 0\nv 1 0 0\nf 1 2\n", "a face has 2 vertices"),
])
def test_read_obj_rejects_bad_files_naming_the_file(tmp_path, text, message):
    path = write_text(tmp_path, text, "bad.obj")
    with pytest.raises(InputError, match=message) as error:
        read_obj(path)
    assert "bad.obj" in str(error.value)


def test_read_obj_rejects_binary_files(tmp_path):
    path = tmp_path / "binary.obj"
    path.write_bytes(b"\x89PNG\r\n\x1a\n\xff\xfe\x00")
    with pytest.raises(InputError, match="not a text file"):
        read_obj(path)
