"""The demo studio: rig validity, expressions that act where their names say, identity, truth consistency."""
import subprocess
import sys

import numpy as np
import pytest

from talkmesh.core.features import FEATURE_INDEX
from talkmesh.studio import performance
from talkmesh.studio.rig import build_rig


def feature(rig, name, weights=None):
    vertices = rig.neutral if weights is None else rig.pose(weights)
    return vertices[rig.feature_vertices[FEATURE_INDEX[name]]]


def triangle_areas(vertices, faces):
    a, b, c = vertices[faces[:, 0]], vertices[faces[:, 1]], vertices[faces[:, 2]]
    return 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)


def test_rig_has_the_size_and_shapes_asked_for(rig):
    assert 3000 <= len(rig.neutral) <= 6000
    assert len(rig.shapes) >= 20
    for name in ("jawOpen", "mouthClose", "mouthFunnel", "mouthPucker", "mouthSmile_L", "mouthSmile_R",
                 "mouthStretch_L", "mouthRollLower", "mouthRollUpper", "mouthPress_L", "mouthLowerDown_L",
                 "mouthUpperUp_R", "eyeBlink_L", "eyeBlink_R", "browInnerUp", "browDown_L", "browDown_R"):
        assert name in rig.shapes
    assert set(rig.regions) == {"lips", "left_eye", "right_eye", "mouth", "face"}
    assert all(len(ids) > 20 for ids in rig.regions.values())


def test_every_expression_is_a_valid_mesh_of_one_connectivity(rig):
    assert len(np.unique(rig.feature_vertices)) == 48
    assert rig.feature_vertices.max() < len(rig.neutral)
    for name, offsets in rig.shapes.items():
        assert offsets.shape == rig.neutral.shape
        assert np.abs(offsets).max() > 0.1, f"{name} barely moves"
        assert triangle_areas(rig.neutral + offsets, rig.faces).min() > 1e-7, f"{name} has a degenerate triangle"
    assert triangle_areas(rig.neutral, rig.faces).min() > 1e-6


def test_lips_part_with_a_real_opening(rig):
    upper, lower = "lip_inner_upper_middle", "lip_inner_lower_middle"
    gap_closed = feature(rig, upper)[1] - feature(rig, lower)[1]
    gap_open = feature(rig, upper, {"jawOpen": 1})[1] - feature(rig, lower, {"jawOpen": 1})[1]
    assert gap_closed < 0.1 and gap_open > 1.0
    # no triangle bridges the slit: the upper and lower inner lip vertices share no triangle
    upper_id = rig.feature_vertices[FEATURE_INDEX[upper]]
    lower_id = rig.feature_vertices[FEATURE_INDEX[lower]]
    assert not np.any(np.isin(upper_id, rig.faces) & np.isin(lower_id, rig.faces).any() &
                      (np.isin(rig.faces, [upper_id, lower_id]).sum(axis=1) == 2).any())
    # jawOpen with mouthClose keeps the jaw down but brings the lips together again
    sealed = {"jawOpen": 1, "mouthClose": 1}
    assert abs(feature(rig, upper, sealed)[1] - feature(rig, lower, sealed)[1]) < 0.1
    assert feature(rig, "chin", sealed)[1] < feature(rig, "chin")[1] - 1.0


def test_expressions_move_what_their_names_say(rig):
    assert feature(rig, "chin", {"jawOpen": 1})[1] < feature(rig, "chin")[1] - 1.5
    for side, other in (("left", "right"), ("right", "left")):
        suffix = side[0].upper()
        opening = lambda weights, eye: feature(rig, f"{eye}_eye_top", weights)[1] - feature(rig, f"{eye}_eye_bottom", weights)[1]
        blink = {f"eyeBlink_{suffix}": 1}
        assert opening(blink, side) < 0.25 * opening(None, side)
        assert opening(blink, other) == pytest.approx(opening(None, other))
        corner = f"lip_outer_{side}_corner"
        assert feature(rig, corner, {f"mouthSmile_{suffix}": 1})[1] > feature(rig, corner)[1] + 0.3
        assert feature(rig, f"lip_outer_{other}_corner", {f"mouthSmile_{suffix}": 1})[1] == pytest.approx(
            feature(rig, f"lip_outer_{other}_corner")[1], abs=1e-3)
        assert feature(rig, f"{side}_brow_middle", {f"browDown_{suffix}": 1})[1] < feature(rig, f"{side}_brow_middle")[1] - 0.2
    width = lambda weights: np.diff([feature(rig, f"lip_outer_{s}_corner", weights)[0] for s in ("right", "left")])[0]
    assert width({"mouthPucker": 1}) < width(None) - 0.5
    assert feature(rig, "lip_outer_upper_middle", {"mouthPucker": 1})[2] > feature(rig, "lip_outer_upper_middle")[2] + 0.5
    assert feature(rig, "right_brow_inner", {"browInnerUp": 1})[1] > feature(rig, "right_brow_inner")[1] + 0.3
    assert feature(rig, "lip_outer_lower_middle", {"mouthRollLower": 1})[2] < feature(rig, "lip_outer_lower_middle")[2] - 0.1


def test_same_seed_same_face_other_seed_other_face(rig):
    again = build_rig(0)
    np.testing.assert_array_equal(again.neutral, rig.neutral)
    np.testing.assert_array_equal(again.faces, rig.faces)
    for name in rig.shapes:
        np.testing.assert_array_equal(again.shapes[name], rig.shapes[name])
    other = build_rig(1)
    eyes = lambda r: np.linalg.norm(feature(r, "left_eye_outer") - feature(r, "right_eye_outer"))
    mouth = lambda r: np.linalg.norm(feature(r, "lip_outer_left_corner") - feature(r, "lip_outer_right_corner"))
    assert abs(eyes(other) - eyes(rig)) > 0.05 or abs(mouth(other) - mouth(rig)) > 0.05
    assert not np.array_equal(other.textures[0], rig.textures[0])


@pytest.fixture(scope="module")
def take(rig):
    speech = performance.speak(["Bob bought a big map."])
    camera = performance.studio_camera(320, 240)
    return speech, camera, performance.perform(rig, speech, camera, seed=4)


def test_truth_points_are_the_projected_feature_vertices(rig, take):
    _, camera, truth = take
    vertices = truth["vertices"].astype(np.float64)[:, rig.feature_vertices]
    camera_points = np.einsum("tij,tkj->tki", truth["R"], vertices) + truth["T"][:, None, :]
    projected = np.einsum("ij,tkj->tki", truth["K"], camera_points)
    projected = projected[..., :2] / projected[..., 2:]
    assert np.abs(projected - truth["points"]).max() < 0.01


def test_truth_homography_maps_the_face_plane_from_frame_zero(rig, take):
    _, camera, truth = take
    point, normal = rig.face_plane
    tangent = np.cross(normal, [1.0, 0.0, 0.0])
    samples = point + np.outer(np.linspace(-4, 4, 9), tangent) + np.outer(np.linspace(-3, 3, 9)[::-1], np.cross(normal, tangent))

    def image(t):
        p = (truth["K"] @ (truth["R"][t] @ samples.T + truth["T"][t][:, None])).T
        return p[:, :2] / p[:, 2:]

    for t in (0, len(truth["R"]) // 2, len(truth["R"]) - 1):
        mapped = np.column_stack([image(0), np.ones(len(samples))]) @ truth["homography"][t].T
        assert np.abs(mapped[:, :2] / mapped[:, 2:] - image(t)).max() < 1e-6
    motion = np.abs(image(len(truth["R"]) - 1) - image(0)).max()
    assert 0.05 < motion < 20  # the head moves, and only a little


def test_head_motion_stays_within_a_person_holding_still(take):
    _, camera, truth = take
    assert np.degrees(np.abs(truth["rotation_rad"])).max() <= 3.0 + 1e-9
    shift_px = np.abs(truth["points"] - truth["points"][0]).max()
    assert shift_px < 25


def test_bilabials_close_the_lips(rig, take):
    _, _, truth = take
    upper = truth["vertices"][:, rig.feature_vertices[FEATURE_INDEX["lip_inner_upper_middle"]], 1]
    lower = truth["vertices"][:, rig.feature_vertices[FEATURE_INDEX["lip_inner_lower_middle"]], 1]
    gap = upper - lower
    bilabial = np.isin(truth["frame_phone"], ["P", "B", "M"])
    vowel = np.isin(truth["frame_phone"], ["AA", "AO", "IH", "AE", "AH"])
    assert bilabial.any() and vowel.any()
    assert gap[bilabial].min() < 0.03
    assert gap[vowel].max() > 0.3


RECORD = """
import sys, numpy as np
from talkmesh.studio import demo, performance
from talkmesh.studio.rig import build_rig
rig = build_rig(0)
demo.record(rig, ["Five vivid violets faded."], performance.studio_camera(160, 120), 3, *sys.argv[1:4])
"""


def test_a_recording_is_identical_across_runs(tmp_path):
    outputs = []
    for run in range(2):
        paths = [tmp_path / f"{run}.npz", tmp_path / f"{run}.wav", tmp_path / f"{run}.txt"]
        subprocess.run([sys.executable, "-c", RECORD, *map(str, paths)], check=True)
        outputs.append(paths)
    with np.load(outputs[0][0]) as first, np.load(outputs[1][0]) as second:
        for key in first.files:
            np.testing.assert_array_equal(first[key], second[key], err_msg=key)
    assert outputs[0][1].read_bytes() == outputs[1][1].read_bytes()


def test_a_saved_rig_loads_back_the_same(rig, tmp_path):
    from talkmesh.studio.rig import load_rig

    rig.save(tmp_path / "rig.npz")
    again = load_rig(tmp_path / "rig.npz")
    np.testing.assert_array_equal(again.neutral, rig.neutral)
    np.testing.assert_array_equal(again.faces, rig.faces)
    assert again.shape_names == rig.shape_names
    np.testing.assert_array_equal(again.pose({"jawOpen": 0.5}), rig.pose({"jawOpen": 0.5}))
    assert all(np.array_equal(a, b) for a, b in zip(again.textures, rig.textures))
    assert {k: list(v) for k, v in again.regions.items()} == {k: list(v) for k, v in rig.regions.items()}
