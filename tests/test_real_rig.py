"""A real ARKit-named blendshape set as the studio rig: file finding, frame and units, and the ICT Face Model."""
import json
from pathlib import Path

import numpy as np
import pytest
from conftest import real_data

from talkmesh.core.errors import InputError
from talkmesh.core.features import FEATURE_INDEX
from talkmesh.core.render import rasterize
from talkmesh.io.ply import write_ply
from talkmesh.studio import performance
from talkmesh.studio.film import Filming
from talkmesh.studio.real_rig import (
    FACE_MIDDLE_Y_CM,
    ICT_FACE_AREA,
    MATERIALS,
    NOSE_TIP_Z_CM,
    arkit_name,
    find_blendshape_files,
    load_blendshape_rig,
    make_rig,
)

ROOT = Path(__file__).resolve().parents[1]


def _write_blendshape_folder(rig, folder, names, scale=1.0, flip_y=False):
    """The procedural rig as a user's blendshape folder: neutral, some expressions, feature_vertices.json."""
    folder.mkdir()
    frame = np.array([1.0, -1.0 if flip_y else 1.0, 1.0]) * scale
    write_ply(folder / "neutral.ply", rig.neutral * frame, rig.faces)
    (folder / "expressions").mkdir()
    for name in names:
        write_ply(folder / "expressions" / f"{name}.ply", (rig.neutral + rig.shapes[name]) * frame, rig.faces)
    (folder / "feature_vertices.json").write_text(json.dumps({"vertices": [int(v) for v in rig.feature_vertices]}))
    return folder


def test_arkit_names_accept_both_side_spellings():
    assert arkit_name("eyeBlink_L") == "eyeBlink_L"
    assert arkit_name("eyeblinkleft") == "eyeBlink_L"
    assert arkit_name("mouthSmileRight") == "mouthSmile_R"
    assert arkit_name("jawLeft") == "jawLeft"
    assert arkit_name("browInnerUp_R") == "browInnerUp_R"
    assert arkit_name("PupilDilate_L") is None
    assert arkit_name("neutral") is None


def test_procedural_rig_round_trips_through_a_blendshape_folder(rig, tmp_path):
    names = ["jawOpen", "eyeBlink_L", "mouthSmile_R"]
    folder = _write_blendshape_folder(rig, tmp_path / "rig", names)
    (folder / "expressions" / "notAShape.ply").write_bytes((folder / "neutral.ply").read_bytes())
    neutral, expressions = find_blendshape_files(folder)
    assert neutral.name == "neutral.ply" and list(expressions) == sorted(names)
    loaded = load_blendshape_rig(folder)
    assert loaded.shape_names == sorted(names)
    for name in names:
        np.testing.assert_allclose(loaded.shapes[name], rig.shapes[name], atol=1e-5)
    np.testing.assert_array_equal(loaded.feature_vertices, rig.feature_vertices)
    np.testing.assert_array_equal(loaded.faces, rig.faces)
    points = loaded.neutral[loaded.feature_vertices]
    assert points[FEATURE_INDEX["nose_tip"], 2] == pytest.approx(NOSE_TIP_Z_CM)
    assert 0.5 * (points[:8, 1].mean() + points[18:30, 1].mean()) == pytest.approx(FACE_MIDDLE_Y_CM)
    assert set(np.unique(loaded.part)) == {MATERIALS.index("skin")}  # an unknown rig is all skin
    assert loaded.uv.min() >= 0.0 and loaded.uv.max() <= 1.0
    assert set(loaded.regions) == {"lips", "left_eye", "right_eye", "mouth", "face"}
    assert len(loaded.regions["face"]) == len(rig.neutral)
    assert abs(loaded.face_plane[1] @ rig.face_plane[1]) > 0.98


def test_millimetre_rig_is_scaled_to_centimetres(rig, tmp_path):
    in_cm = load_blendshape_rig(_write_blendshape_folder(rig, tmp_path / "cm", ["jawOpen"]))
    in_mm = load_blendshape_rig(_write_blendshape_folder(rig, tmp_path / "mm", ["jawOpen"], scale=10.0))
    np.testing.assert_allclose(in_mm.neutral, in_cm.neutral, atol=1e-4)
    np.testing.assert_allclose(in_mm.shapes["jawOpen"], in_cm.shapes["jawOpen"], atol=1e-4)


def test_upside_down_rig_is_refused(rig, tmp_path):
    with pytest.raises(InputError, match="y up"):
        load_blendshape_rig(_write_blendshape_folder(rig, tmp_path / "flipped", ["jawOpen"], flip_y=True))


def test_folder_without_neutral_is_refused(tmp_path):
    (tmp_path / "jawOpen.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    with pytest.raises(InputError, match="neutral"):
        find_blendshape_files(tmp_path)


def test_make_rig_without_folder_is_the_procedural_rig(rig):
    assert len(make_rig(0).neutral) == len(rig.neutral)


# --- the ICT Face Model --------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def ict_rig():
    return make_rig(0, real_data("meshes", "ict-facekit"))


def _weights(rig, **named):
    weights = np.zeros(len(rig.shapes))
    for name, value in named.items():
        weights[rig.shape_names.index(name)] = value
    return weights


def _lid_gap(vertices, rig, side):
    top, bottom = rig.feature_vertices[[FEATURE_INDEX[f"{side}_eye_top"], FEATURE_INDEX[f"{side}_eye_bottom"]]]
    return np.linalg.norm(vertices[top] - vertices[bottom])


@pytest.mark.data
def test_ict_rig_has_the_arkit_shapes(ict_rig):
    assert len(ict_rig.shapes) >= 20
    assert {"jawOpen", "eyeBlink_L", "eyeBlink_R", "mouthClose", "mouthFunnel", "browInnerUp"} <= set(ict_rig.shapes)
    assert "browInnerUp_L" not in ict_rig.shapes and "PupilDilate_L" not in ict_rig.shapes
    n = len(ict_rig.neutral)
    assert n == 26719 and ict_rig.faces.dtype == np.int32 and ict_rig.face_part.shape == (len(ict_rig.faces),)
    assert all(offset.shape == (n, 3) for offset in ict_rig.shapes.values())
    assert set(np.unique(ict_rig.face_part)) == set(range(len(MATERIALS))) == set(range(len(ict_rig.textures)))
    # the head is about 25 cm wide, and sits where the procedural face does
    width = np.ptp(ict_rig.neutral[:, 0])
    assert 20.0 < width < 30.0
    assert ict_rig.neutral[ict_rig.feature_vertices[FEATURE_INDEX["nose_tip"]], 2] == pytest.approx(NOSE_TIP_Z_CM)


@pytest.mark.data
def test_ict_jaw_open_lowers_the_chin(ict_rig):
    chin = ict_rig.feature_vertices[FEATURE_INDEX["chin"]]
    opened = ict_rig.pose(_weights(ict_rig, jawOpen=1.0))
    assert ict_rig.neutral[chin, 1] - opened[chin, 1] > 1.5


@pytest.mark.data
def test_ict_blink_left_closes_only_the_subjects_left_eye(ict_rig):
    left_top = ict_rig.feature_vertices[FEATURE_INDEX["left_eye_top"]]
    assert ict_rig.neutral[left_top, 0] > 0  # the subject's left is +x
    blinked = ict_rig.pose(_weights(ict_rig, eyeBlink_L=1.0))
    assert _lid_gap(blinked, ict_rig, "left") < 0.3 * _lid_gap(ict_rig.neutral, ict_rig, "left")
    assert _lid_gap(blinked, ict_rig, "right") == pytest.approx(_lid_gap(ict_rig.neutral, ict_rig, "right"), rel=0.05)


@pytest.mark.data
def test_ict_feature_vertices_are_distinct_face_vertices_in_image_order(ict_rig):
    ids = ict_rig.feature_vertices
    assert ids.shape == (48,) and len(np.unique(ids)) == 48
    assert ((ids >= ICT_FACE_AREA[0]) & (ids < ICT_FACE_AREA[1])).all()
    points = ict_rig.neutral[ids]
    x = {name: points[index, 0] for name, index in FEATURE_INDEX.items()}
    # "right" is the subject's right: negative x, the viewer's left
    assert x["right_eye_outer"] < x["right_eye_inner"] < 0 < x["left_eye_inner"] < x["left_eye_outer"]
    assert x["lip_outer_right_corner"] < x["lip_outer_upper_middle"] < x["lip_outer_left_corner"]
    assert x["right_cheek"] < x["right_chin"] < x["left_chin"] < x["left_cheek"]
    y = {name: points[index, 1] for name, index in FEATURE_INDEX.items()}
    assert y["nose_bridge"] > y["nose_tip"] > y["lip_outer_upper_middle"] > y["below_lower_lip"] > y["chin"]
    for name in ("lips", "left_eye", "right_eye", "mouth"):
        assert len(ict_rig.regions[name]) > 100
    assert np.isin(ids[18:38], ict_rig.regions["lips"]).all()
    assert ict_rig.face_plane[1, 2] > 0.9


@pytest.mark.data
def test_ict_performance_points_are_the_projected_feature_vertices(ict_rig):
    camera = performance.studio_camera(320, 240)
    speech = performance.speak(["Open the window."])
    result = performance.perform(ict_rig, speech, camera, seed=0)
    frames = len(result["weights"])
    assert result["points"].shape == (frames, 48, 2) and result["weights"].shape[1] == len(ict_rig.shapes)
    assert result["weights"][:, ict_rig.shape_names.index("jawOpen")].max() > 0.2
    for t in (0, frames // 2):
        features = ict_rig.pose(result["weights"][t])[ict_rig.feature_vertices]
        camera_points = features @ result["R"][t].T + result["T"][t]
        np.testing.assert_allclose(result["points"][t], camera.project(camera_points), atol=1e-3)
        assert (result["points"][t] > 0).all() and (result["points"][t] < [320, 240]).all()
        # the points land on the rendered surface: the visible depth there is the feature's own
        vertices = ict_rig.pose(result["weights"][t]) @ result["R"][t].T + result["T"][t]
        depth = rasterize(camera, vertices, ict_rig.faces).depth
        columns, rows = np.round(result["points"][t]).astype(int).T
        visible = np.abs(depth[rows, columns] - camera_points[:, 2]) < 0.5
        assert visible.mean() > 0.8


@pytest.mark.data
def test_ict_film_shows_a_face_whose_mouth_opens(ict_rig):
    camera = performance.studio_camera(320, 240)
    weights = np.stack([_weights(ict_rig), _weights(ict_rig, jawOpen=1.0)])
    poses = {"weights": weights, "R": np.stack([performance.RIG_TO_CAMERA] * 2),
             "T": np.array([[0.0, 0.0, performance.DISTANCE_CM]] * 2)}
    filming = Filming(ict_rig, poses, camera, seed=0)
    closed, opened = (frame.astype(np.float64) for frame in filming.frames(0, 2))
    coverage = (rasterize(camera, ict_rig.neutral @ performance.RIG_TO_CAMERA.T + poses["T"][0],
                          ict_rig.faces).face_id >= 0).mean()
    assert 0.3 < coverage < 0.9
    points = camera.project(ict_rig.neutral[ict_rig.feature_vertices] @ performance.RIG_TO_CAMERA.T + poses["T"][0])
    mouth = points[18:30]
    (left, top), (right, bottom) = mouth.min(axis=0).astype(int), mouth.max(axis=0).astype(int)
    change = np.abs(opened - closed).mean(axis=2)
    assert change[top:bottom + 10, left:right + 1].mean() > 20.0
    eyes = points[:8]
    (left, top), (right, bottom) = eyes.min(axis=0).astype(int), eyes.max(axis=0).astype(int)
    assert change[top:bottom + 1, left:right + 1].mean() < 3.0
