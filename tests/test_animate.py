"""The drive path's solve over a clip: the head's pose in perspective, and the two-pass depth."""
import numpy as np
from helpers.meshes import prepared_rig
from scipy.spatial.transform import Rotation

from talkmesh.core.features import FEATURE_INDEX
from talkmesh.meshik import animate as animation
from talkmesh.meshik.constraints import camera_matrix
from talkmesh.report.metrics import face_width, lip_vertex_error


def test_a_jaw_opening_filmed_in_perspective_is_solved_better_with_the_camera_than_with_an_affine_one(rig, monkeypatch, tmp_path):
    names = ["neutral", *rig.shape_names]
    prepared = prepared_rig(rig)
    jaw = names.index("jawOpen") - 1
    weights = np.zeros((6, len(rig.shape_names)))
    weights[:, jaw] = [0.0, 0.2, 0.4, 0.6, 0.8, 0.6]
    truth = rig.pose_sequence(weights)
    camera = camera_matrix(30, (640, 480))
    flip = np.diag([1.0, -1.0, -1.0])
    points = []
    for frame, yaw in enumerate([0.0, 1.0, 2.0, 1.0, -1.0, -2.0]):
        rotation = flip @ Rotation.from_euler("yx", [yaw, 0.5 * yaw], degrees=True).as_matrix()
        in_camera = truth[frame][rig.feature_vertices] @ rotation.T + [0.2 * yaw, 0.0, 55.0]
        pixels = in_camera @ camera.T
        points.append(pixels[:, :2] / pixels[:, 2:])
    written = {}
    monkeypatch.setattr(animation, "write_ply", lambda path, vertices, faces: written.__setitem__(path.name, vertices))

    def lip_error(**options):
        written.clear()
        animation.animate(prepared, np.stack(points), tmp_path / "meshes", constraint_weight=1.0, weight_bounds=(0, 1),
                          head_pose=True, neutral_frame=0, **options)
        meshes = np.stack([written[name] for name in sorted(written)])
        return lip_vertex_error(meshes, truth, rig.regions["lips"], face_width(rig.neutral, rig.regions["face"]))

    perspective, affine = lip_error(field_of_view_deg=30, image_size=(640, 480)), lip_error()
    # measured: 0.17 against 1.11 % of the face width
    assert perspective < 0.25 * affine, (perspective, affine)


def test_a_point_of_weight_zero_leaves_the_meshes_as_if_it_were_not_tracked(rig, monkeypatch, tmp_path):
    prepared = prepared_rig(rig)
    weights = np.zeros((3, len(rig.shape_names)))
    weights[:, rig.shape_names.index("jawOpen")] = [0.0, 0.3, 0.6]
    points = rig.pose_sequence(weights)[:, rig.feature_vertices, :2] * [20.0, -20.0] + [320.0, 240.0]
    wrong = points.copy()
    corner = FEATURE_INDEX["lip_inner_left_corner"]
    wrong[1:, corner] += [6.0, -4.0]    # the tracker lost it as the mouth opened
    written = {}
    monkeypatch.setattr(animation, "write_ply", lambda path, vertices, faces: written.__setitem__(path.name, vertices))

    def meshes(tracked, point_weights):
        written.clear()
        animation.animate(prepared, tracked, tmp_path / "meshes", constraint_weight=0.3, point_weights=point_weights)
        return np.stack([written[name] for name in sorted(written)])

    freed = {"lip_inner_left_corner": 0}
    np.testing.assert_allclose(meshes(wrong, freed), meshes(points, freed), atol=1e-9)
    assert np.abs(meshes(wrong, None) - meshes(points, None)).max() > 1e-3
