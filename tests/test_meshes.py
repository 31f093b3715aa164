"""Example-mesh sets: loading, the checks at the door, and simplification with one shared connectivity."""
import json
from pathlib import Path

import numpy as np
import pytest
from conftest import real_data
from helpers.meshes import wavy_grid

from talkmesh.core.errors import InputError
from talkmesh.io.obj import read_obj, write_obj
from talkmesh.io.ply import write_ply
from talkmesh.meshik.examples import (
    ExampleSet,
    check_triangles,
    check_vertex_ids,
    load_examples,
    load_mesh,
    read_vertex_ids,
    simplify_examples,
    tell_duplicates_apart,
)

REPOSITORY = Path(__file__).resolve().parents[1]
ICT_FACE_VERTICES = 9409  # the ICT Face Model's face area is vertices 0..9408


def write_example_folder(folder, count=3):
    vertices, faces = wavy_grid(8, 6)
    folder.mkdir()
    write_obj(folder / "a_neutral.obj", vertices, faces)
    for index in range(1, count):
        write_obj(folder / f"expression{index}.obj", vertices * (1 + 0.1 * index), faces)
    return vertices, faces


def test_load_examples_reads_a_folder_and_finds_the_neutral(tmp_path):
    vertices, faces = write_example_folder(tmp_path / "rig")
    write_ply(tmp_path / "rig" / "z_smile.ply", vertices + 0.01, faces)
    examples = load_examples(tmp_path / "rig")
    assert examples.names == ("a_neutral", "expression1", "expression2", "z_smile")
    assert examples.vertices.shape == (4, len(vertices), 3)
    assert examples.reference == 0
    np.testing.assert_allclose(examples.vertices[2], vertices * 1.2)
    np.testing.assert_allclose(examples.vertices[3], vertices + 0.01, atol=1e-6)  # PLY stores float32
    np.testing.assert_array_equal(examples.faces, faces)


def test_load_examples_accepts_a_glob_a_list_and_a_named_reference(tmp_path):
    write_example_folder(tmp_path / "rig")
    by_glob = load_examples(str(tmp_path / "rig" / "expr*.obj"), reference="expression2")
    assert by_glob.names == ("expression1", "expression2") and by_glob.reference == 1
    by_list = load_examples([tmp_path / "rig" / "expression1.obj", tmp_path / "rig" / "a_neutral.obj"], reference=0)
    assert by_list.names == ("a_neutral", "expression1") and by_list.reference == 0


def test_load_examples_names_the_file_with_other_connectivity(tmp_path):
    vertices, faces = write_example_folder(tmp_path / "rig")
    write_obj(tmp_path / "rig" / "extra_vertex.obj", np.vstack([vertices, [[9, 9, 9]]]), faces)
    with pytest.raises(InputError, match=r"extra_vertex\.obj: has 49 vertices, the reference a_neutral\.obj has 48"):
        load_examples(tmp_path / "rig")
    (tmp_path / "rig" / "extra_vertex.obj").unlink()
    swapped = faces.copy()
    swapped[5] = swapped[5, [0, 2, 1]]
    write_obj(tmp_path / "rig" / "reordered.obj", vertices, swapped)
    with pytest.raises(InputError, match=r"reordered\.obj: 1 triangles differ .* triangle 5"):
        load_examples(tmp_path / "rig")


def test_load_examples_rejects_zero_area_triangles_on_the_reference(tmp_path):
    vertices, faces = wavy_grid(8, 6)
    faces = np.vstack([faces, [[0, 1, 1]]])
    (tmp_path / "rig").mkdir()
    write_obj(tmp_path / "rig" / "neutral.obj", vertices, faces)
    with pytest.raises(InputError, match="neutral.obj: 1 triangles have zero area"):
        load_examples(tmp_path / "rig")


def test_load_examples_reports_empty_sources_and_unknown_references(tmp_path):
    with pytest.raises(InputError, match="matches no .obj or .ply"):
        load_examples(tmp_path / "*.obj")
    write_example_folder(tmp_path / "rig")
    with pytest.raises(InputError, match="meshes.reference: 'frown' is not one of the examples"):
        load_examples(tmp_path / "rig", reference="frown")
    with pytest.raises(InputError, match="suffix '.stl'"):
        load_mesh(tmp_path / "head.stl")


def test_check_triangles_rejects_vertices_outside_every_triangle():
    vertices, faces = wavy_grid(5, 5)
    with pytest.raises(InputError, match="1 vertices belong to no triangle"):
        check_triangles(np.vstack([vertices, [[5, 5, 5]]]), faces, "rig.obj")


@pytest.mark.parametrize("ids, message", [
    ([0, 5, 48], r"vertex ids \[48\] are outside the mesh's 0..47"),
    ([0, -1], r"vertex ids \[-1\] are outside"),
    ([3, 4, 3], "vertex id 3 appears more than once"),
    ([1.5, 2], "whole numbers"),
    ([], "non-empty"),
])
def test_check_vertex_ids_names_the_problem(ids, message):
    with pytest.raises(InputError, match=message):
        check_vertex_ids(ids, 48, "feature_vertices.json")


def test_read_vertex_ids_reads_a_json_list(tmp_path):
    path = tmp_path / "feature_vertices.json"
    path.write_text(json.dumps([4, 8, 15]))
    np.testing.assert_array_equal(read_vertex_ids(path, 20), [4, 8, 15])
    path.write_text(json.dumps({"names": ["a", "b"], "vertices": [3, 9]}))
    np.testing.assert_array_equal(read_vertex_ids(path, 20), [3, 9])
    path.write_text(json.dumps({"ids": [4]}))
    with pytest.raises(InputError, match="not a JSON list of integers"):
        read_vertex_ids(path, 20)


def test_simplify_examples_keeps_a_vertex_subset_shared_by_all_examples():
    vertices, faces = wavy_grid()
    bent = vertices + np.column_stack([np.zeros(len(vertices)), 0.1 * vertices[:, 0] ** 2, 0.2 * vertices[:, 1]])
    examples = ExampleSet(names=("neutral", "bent"), vertices=np.stack([vertices, bent]), faces=faces, reference=0)
    keep = np.array([30, 211, 250, 301])
    result = simplify_examples(examples, 200, keep=keep)
    simplified = result.examples
    assert abs(len(result.vertex_ids) - 200) <= 10
    np.testing.assert_array_equal(simplified.vertices, examples.vertices[:, result.vertex_ids])
    np.testing.assert_array_equal(result.vertex_ids[result.remap(keep)], keep)
    check_triangles(simplified.neutral, simplified.faces, "simplified")
    boundary = np.flatnonzero((vertices[:, 0] == 0) | (vertices[:, 0] == 1.2) | (vertices[:, 1] == 0)
                              | (vertices[:, 1] == 1))
    assert np.isin(boundary, result.vertex_ids).all()
    dropped = np.setdiff1d(np.arange(len(vertices)), result.vertex_ids)[:1]
    with pytest.raises(InputError, match="removed by simplification"):
        result.remap(dropped)


def seamed_sheet():
    """A wavy sheet cut along one column: the right part's triangles use copies of the seam's vertices (at the
    same positions in the neutral), and an expression lifts the right part, copies included. Returns the
    example set, the seam's ids, their copies' ids and each vertex's side (0 left, 1 right)."""
    columns, rows = 12, 10
    vertices, faces = wavy_grid(columns, rows)
    ids = np.arange(columns * rows).reshape(columns, rows)
    seam, copies = ids[6], np.arange(len(vertices), len(vertices) + rows)
    vertices = np.vstack([vertices, vertices[seam]])
    right = np.isin(faces, ids[7:]).any(axis=1)
    to_copy = np.arange(len(vertices))
    to_copy[seam] = copies
    faces = np.where(right[:, None], to_copy[faces], faces)
    side = np.zeros(len(vertices), np.int64)
    side[ids[7:].ravel()] = side[copies] = 1
    lifted = vertices + np.outer(side, [0.0, 0.0, 0.2])
    examples = ExampleSet(names=("neutral", "lifted"), vertices=np.stack([vertices, lifted]), faces=faces,
                          reference=0)
    return examples, seam, copies, side


def test_tell_duplicates_apart_moves_only_the_second_and_later_vertex_at_a_position():
    examples, _, copies, _ = seamed_sheet()
    apart = tell_duplicates_apart(examples.neutral)
    moved = np.flatnonzero((apart != examples.neutral).any(axis=1))
    np.testing.assert_array_equal(moved, copies)
    assert len(np.unique(apart, axis=0)) == len(apart)
    assert np.abs(apart - examples.neutral).max() < 1e-8


def test_simplify_keeps_vertices_that_share_a_position_apart_with_their_own_triangles_and_motion():
    examples, seam, copies, side = seamed_sheet()
    result = simplify_examples(examples, 60, keep=[seam[4], copies[4]])
    simplified = result.examples
    assert len(result.vertex_ids) < 0.6 * examples.vertices.shape[1]
    # both the seam and its copies survive (they are on the boundary) and each is found back
    assert np.isin(seam, result.vertex_ids).all() and np.isin(copies, result.vertex_ids).all()
    np.testing.assert_array_equal(result.vertex_ids[result.remap([seam[4], copies[4]])], [seam[4], copies[4]])
    np.testing.assert_array_equal(simplified.vertices, examples.vertices[:, result.vertex_ids])
    # no triangle joins the two sides: the cut is still there
    assert (np.ptp(side[result.vertex_ids][simplified.faces], axis=1) == 0).all()
    check_triangles(simplified.neutral, simplified.faces, "simplified")


@pytest.mark.data
def test_the_whole_ict_head_as_shipped_simplifies_to_3200_vertices_and_maps_back(tmp_path):
    from talkmesh.meshik.animate import prepare_examples
    from talkmesh.meshik.feature_vertices import features_from_ibug68
    from talkmesh.studio.real_rig import ICT_FACE_AREA

    ict = real_data("meshes", "ict-facekit")
    folder = tmp_path / "ict"
    folder.mkdir()
    for path in (ict / "generic_neutral_mesh.obj", ict / "expressions" / "jawOpen.obj",
                 ict / "expressions" / "eyeBlink_L.obj"):
        (folder / path.name).symlink_to(path)
    neutral, _ = read_obj(ict / "generic_neutral_mesh.obj")
    _, counts = np.unique(neutral, axis=0, return_counts=True)
    assert (counts > 1).sum() == 123  # as shipped: 123 positions shared by two to eight vertices
    landmarks = json.loads((ict / "vertex_indices.json").read_text())["idx_to_landmark_verts"]
    handles = features_from_ibug68(landmarks, neutral, np.arange(*ICT_FACE_AREA))
    (folder / "features.json").write_text(json.dumps(handles.tolist()))
    prepare_examples(folder, folder / "features.json", tmp_path / "examples.npz", reference="generic_neutral_mesh",
                     simplify_to=3200)
    prepared = np.load(tmp_path / "examples.npz")
    source_ids = prepared["source_ids"]
    assert 3100 <= len(source_ids) <= 3300
    np.testing.assert_array_equal(source_ids[prepared["handles"]], handles)
    full = np.stack([read_obj(folder / f"{name}.obj")[0] for name in prepared["names"]])
    np.testing.assert_array_equal(prepared["vertices"], full[:, source_ids])
    check_triangles(prepared["vertices"][int(prepared["reference"])], prepared["faces"], "ICT simplified")


@pytest.mark.data
def test_ict_face_area_simplifies_to_3200_vertices_with_shared_connectivity():
    ict = real_data("meshes", "ict-facekit")
    names = ["generic_neutral_mesh", "jawOpen", "mouthSmile_L"]
    paths = [ict / "generic_neutral_mesh.obj", ict / "expressions" / "jawOpen.obj",
             ict / "expressions" / "mouthSmile_L.obj"]
    meshes = [read_obj(path) for path in paths]
    faces = meshes[0][1][(meshes[0][1] < ICT_FACE_VERTICES).all(axis=1)]
    examples = ExampleSet(names=tuple(names), vertices=np.stack([mesh[0][:ICT_FACE_VERTICES] for mesh in meshes]),
                          faces=faces, reference=0)
    check_triangles(examples.neutral, faces, paths[0])
    landmarks = json.loads((ict / "vertex_indices.json").read_text())["idx_to_landmark_verts"]
    keep = np.array([vertex for vertex in landmarks if vertex < ICT_FACE_VERTICES])
    result = simplify_examples(examples, 3200, keep=keep)
    assert 3100 <= len(result.vertex_ids) <= 3300
    np.testing.assert_array_equal(result.vertex_ids[result.remap(keep)], keep)
    simplified = result.examples
    np.testing.assert_array_equal(simplified.vertices, examples.vertices[:, result.vertex_ids])
    assert simplified.faces.max() == len(result.vertex_ids) - 1
    check_triangles(simplified.neutral, simplified.faces, "ICT simplified")
