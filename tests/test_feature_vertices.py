"""The 48 feature vertices of a user's meshes: the order of their sources, and found on a render of the neutral."""
import json
import logging

import numpy as np
import pytest
from conftest import real_data
from helpers.meshes import bend, wavy_grid
from scipy.spatial import cKDTree

from talkmesh.core.errors import InputError
from talkmesh.core.features import EYE_OUTER_CORNERS, FEATURE_INDEX
from talkmesh.io.ply import write_ply
from talkmesh.meshik.animate import prepare_examples
from talkmesh.meshik.feature_vertices import (
    feature_vertices_beside,
    features_from_ibug68,
    find_feature_vertices,
    landmark_parts,
)
from talkmesh.tracking.landmarks import IBUG68_TO_POINTS

GROUPS = {"eyes": range(8), "brows": range(8, 14), "nose": range(14, 18), "outer lips": range(18, 30),
          "inner lips": range(30, 38), "jaw and chin": range(38, 48)}


def distances_in_eye_spans(vertices, found, truth):
    """Distance of each found feature vertex to the true one, in % of the true outer eye corners' distance. (48,)"""
    eye_span = np.linalg.norm(vertices[truth[EYE_OUTER_CORNERS[0]]] - vertices[truth[EYE_OUTER_CORNERS[1]]])
    return 100 * np.linalg.norm(vertices[found] - vertices[truth], axis=1) / eye_span


def test_feature_vertices_found_on_the_demo_rig_lie_near_its_own_in_either_frame(rig):
    found = find_feature_vertices(rig.neutral, rig.faces, "the demo rig")
    assert len(np.unique(found)) == 48
    distance = distances_in_eye_spans(rig.neutral, found, np.asarray(rig.feature_vertices))
    # measured (benchmarks/feature_vertices.py): mean 7.1 %, worst 21.1 % (left cheek); lips 2.7 and 4.9 %.
    # The rest is what the detector and the rig each mean by a point (brows without hair, the jaw line).
    assert distance.mean() < 9.0 and distance.max() < 26.0
    assert distance[list(GROUPS["outer lips"])].mean() < 4.0 and distance[list(GROUPS["inner lips"])].mean() < 6.5
    assert distance[list(GROUPS["eyes"])].max() < 14.0
    # the same mesh in Blender's frame (z up, the face towards -y)
    z_up = np.column_stack([rig.neutral[:, 0], -rig.neutral[:, 2], rig.neutral[:, 1]])
    np.testing.assert_array_equal(find_feature_vertices(z_up, rig.faces, "the demo rig, z up"), found)


@pytest.fixture
def examples(rig, tmp_path):
    """The demo rig's neutral and two expressions in a folder with no feature-vertex file."""
    folder = tmp_path / "meshes"
    folder.mkdir()
    for name in ("neutral", "jawOpen", "mouthSmile_L"):
        offsets = rig.shapes[name] if name != "neutral" else 0.0
        write_ply(folder / f"{name}.ply", rig.neutral + offsets, rig.faces)
    return folder


def handles(path):
    return np.load(path)["handles"]


def test_prepare_examples_takes_the_given_file_then_the_ones_beside_the_meshes(rig, examples, tmp_path, caplog):
    own = np.asarray(rig.feature_vertices)
    rng = np.random.default_rng(0)
    landmarks = rng.choice(len(rig.neutral), 68, replace=False)
    (examples / "vertex_indices.json").write_text(json.dumps({"idx_to_landmark_verts": landmarks.tolist()}))
    (examples / "feature_vertices.json").write_text(json.dumps({"vertices": own[::-1].tolist()}))
    given = tmp_path / "given.json"
    given.write_text(json.dumps(own.tolist()))
    caplog.set_level(logging.INFO, logger="talkmesh")

    prepare_examples(examples, given, tmp_path / "given.npz")
    np.testing.assert_array_equal(handles(tmp_path / "given.npz"), own)
    assert f"feature vertices from {given}" in caplog.text

    # a list of files: beside them is the neutral mesh's folder
    files = [examples / "jawOpen.ply", examples / "neutral.ply"]
    prepare_examples(files, None, tmp_path / "beside.npz")
    np.testing.assert_array_equal(handles(tmp_path / "beside.npz"), own[::-1])
    assert f"feature vertices from {examples / 'feature_vertices.json'}" in caplog.text

    (examples / "feature_vertices.json").unlink()
    prepare_examples(str(examples / "*.ply"), None, tmp_path / "ibug.npz")
    # the candidates: the connected parts of the mesh the landmarks lie on
    expected = features_from_ibug68(landmarks, rig.neutral, landmark_parts(landmarks, rig.faces, len(rig.neutral)))
    np.testing.assert_array_equal(handles(tmp_path / "ibug.npz"), expected)
    single = np.flatnonzero((IBUG68_TO_POINTS == 1.0).any(axis=1))  # points the detector takes from one landmark
    np.testing.assert_array_equal(expected[single], landmarks[IBUG68_TO_POINTS[single].argmax(axis=1)])
    assert f"feature vertices from {examples / 'vertex_indices.json'}" in caplog.text


def test_feature_vertices_from_68_landmarks_are_the_detectors_points_and_distinct():
    rng = np.random.default_rng(1)
    landmarks = np.arange(68)
    vertices = rng.uniform(-10.0, 10.0, (68, 3))
    vertices[8] = vertices[57] + [0.0, -4.0, 0.0]
    lip_to_chin = 0.5 * (vertices[57] + vertices[8])
    vertices[58] = lip_to_chin + [0.1, 0.0, 0.0]  # a lip landmark nearest to the middle of 57 and 8
    lid_middle = 0.5 * (vertices[37] + vertices[38])
    # vertices 68, 69, 70: near the lid's middle, a little further from the lip-to-chin middle than 58, the lid again
    vertices = np.vstack([vertices, lid_middle + 0.01, lip_to_chin + [0.0, 0.0, 0.13], lid_middle + 0.05])
    ids = features_from_ibug68(landmarks, vertices, np.arange(len(vertices)))
    assert len(np.unique(ids)) == 48
    assert ids[FEATURE_INDEX["right_eye_top"]] == 68  # nearest to the mean of lid landmarks 37 and 38
    assert ids[FEATURE_INDEX["chin"]] == 8 and ids[FEATURE_INDEX["right_jaw_upper"]] == 4  # the detector's jaw
    # landmark 58's own point (distance 0) keeps its vertex; below the lower lip takes its next nearest
    assert ids[FEATURE_INDEX["lip_outer_lower_2"]] == 58 and ids[FEATURE_INDEX["below_lower_lip"]] == 69
    # only candidates are taken: without vertex 68 the lid's top goes to its next nearest
    without = np.setdiff1d(np.arange(len(vertices)), [68])
    assert features_from_ibug68(landmarks, vertices, without)[FEATURE_INDEX["right_eye_top"]] == 70


def test_prepare_examples_finds_the_feature_vertices_when_none_are_listed(rig, examples, tmp_path, caplog):
    # a vertex_indices.json without the 68 landmarks (as the glTF export writes one) is no source
    (examples / "vertex_indices.json").write_text(json.dumps({"expressions": ["jawOpen"]}))
    caplog.set_level(logging.INFO, logger="talkmesh")
    prepare_examples(examples, None, tmp_path / "found.npz", simplify_to=2000)
    assert f"{examples / 'neutral.ply'}: 48 feature vertices found on a frontal render" in caplog.text
    prepared = np.load(tmp_path / "found.npz")
    found = prepared["source_ids"][prepared["handles"]]  # found on the full mesh, kept through the decimation
    np.testing.assert_array_equal(found, find_feature_vertices(rig.neutral, rig.faces, "the demo rig"))


def test_a_mesh_with_no_face_on_its_render_is_refused_naming_it_and_nothing_is_written(tmp_path):
    vertices, faces = wavy_grid()
    folder = tmp_path / "sheet"
    folder.mkdir()
    write_ply(folder / "neutral.ply", vertices, faces)
    write_ply(folder / "bent.ply", bend(vertices, 1.2), faces)
    out = tmp_path / "prepared"
    with pytest.raises(InputError) as error:
        prepare_examples(folder, None, out / "examples.npz")
    assert error.value.where == str(folder / "neutral.ply")
    assert "no face was found" in error.value.problem and "meshes.feature_vertices" in error.value.fix
    assert not out.exists()


def test_the_config_takes_the_example_meshes_as_a_folder_a_glob_or_a_list_of_files(repo_root):
    import yaml

    from talkmesh.core.settings import validate_config

    schema = repo_root / "workflow/schemas/config.schema.yaml"
    config = yaml.safe_load((repo_root / "config.yaml").read_text())
    for examples in ("meshes", "meshes/*.obj", ["meshes/neutral.obj", "meshes/jawOpen.obj"]):
        config["meshes"]["examples"] = examples
        validate_config(config, schema)
    for wrong in ([], [3], 3):
        config["meshes"]["examples"] = wrong
        with pytest.raises(InputError, match=r"meshes\.examples"):
            validate_config(config, schema)


# --- the ICT Face Model ----------------------------------------------------------------------------------------

@pytest.mark.data
def test_feature_vertices_found_on_the_ict_neutral_lie_near_its_landmark_list():
    from talkmesh.meshik.examples import load_mesh

    ict = real_data("meshes", "ict-facekit")
    vertices, faces = load_mesh(ict / "generic_neutral_mesh.obj")
    landmarks = np.array(json.loads((ict / "vertex_indices.json").read_text())["idx_to_landmark_verts"])
    face_area = np.arange(9409)  # ICT's face (talkmesh.studio.real_rig.ICT_FACE_AREA)
    listed = features_from_ibug68(landmarks, vertices, face_area)
    # the landmarks weighed the detector's way, each to its nearest face vertex (no two share one on ICT)
    _, detector_way = cKDTree(vertices[face_area]).query(IBUG68_TO_POINTS @ vertices[landmarks])
    np.testing.assert_array_equal(listed, face_area[detector_way])
    # meshik_prepare's default candidates, the parts the landmarks lie on, keep the lids' middles off the eyeballs
    beside = feature_vertices_beside(ict, vertices, faces=faces)
    np.testing.assert_array_equal(beside[0], listed)
    found = find_feature_vertices(vertices, faces, ict)
    distance = distances_in_eye_spans(vertices, found, listed)
    # measured (benchmarks/feature_vertices.py), mean and worst % of the eye span per group: eyes 3.0 / 5.2,
    # brows 8.3 / 9.1, nose 5.0 / 7.0, outer lips 2.6 / 4.5, inner lips 2.6 / 4.4, jaw 8.8 / 13.9; all 4.9 / 13.9.
    # (From the list's old reading, jaw iBUG 0, 2, ..., 16 and one lid landmark: eyes 5.9, jaw 27.2, all 9.2.)
    bounds = {"eyes": (4.5, 7), "brows": (10.5, 12), "nose": (7, 9.5), "outer lips": (4, 6.5), "inner lips": (4, 6.5),
              "jaw and chin": (11.5, 18)}
    for group, (mean_bound, worst_bound) in bounds.items():
        group_distance = distance[list(GROUPS[group])]
        assert group_distance.mean() < mean_bound and group_distance.max() < worst_bound, (group, group_distance)
    assert distance.mean() < 6.5, distance.round(1)
