"""The 2D-to-3D feature mapping: bounding-box ratios from the neutral frame, y flip, exact recovery under an
orthographic projection."""
import numpy as np
import pytest

from talkmesh.core.errors import InputError
from talkmesh.core.features import FEATURE_INDEX, LEFT_EYE, MOUTH, RIGHT_EYE
from talkmesh.corpus.homography import stabilize_points
from talkmesh.meshik.constraints import FeatureMapping


def project(vertices, scale=(40.0, 36.0), centre=(320.0, 260.0)):
    """Orthographic image of mesh points: x right, y down (mesh y up)."""
    return np.column_stack([centre[0] + scale[0] * vertices[:, 0], centre[1] - scale[1] * vertices[:, 1]])


@pytest.fixture
def neutral(rig):
    return rig.neutral[rig.feature_vertices]


def test_orthographic_projection_of_known_motion_recovers_the_mesh_displacements(rig, neutral):
    mapping = FeatureMapping.from_neutral(project(neutral), neutral)
    for weights in ({"jawOpen": 0.8}, {"mouthSmile_L": 1.0, "eyeBlink_R": 1.0}, {"browInnerUp": 1, "mouthPucker": 0.6}):
        moved = rig.pose(weights)[rig.feature_vertices]
        np.testing.assert_allclose(mapping.targets(project(moved)), moved[:, :2], atol=1e-9)
        targets = mapping.targets(project(moved), depth=True)
        np.testing.assert_allclose(targets[:, 2], neutral[:, 2])
    np.testing.assert_allclose(mapping.ratios["mouth"], [1 / 40, 1 / 36])


def test_image_down_is_mesh_down(neutral):
    points0 = project(neutral)
    mapping = FeatureMapping.from_neutral(points0, neutral)
    chin = FEATURE_INDEX["chin"]
    lowered = points0.copy()
    lowered[chin, 1] += 10  # 10 px further down the image
    assert mapping.targets(lowered)[chin, 1] < neutral[chin, 1] - 0.2
    assert mapping.targets(lowered)[chin, 0] == pytest.approx(neutral[chin, 0])


def test_ratios_are_computed_once_on_the_neutral_frame(neutral):
    points0 = project(neutral)
    mapping = FeatureMapping.from_neutral(points0, neutral)
    before = {name: ratio.copy() for name, ratio in mapping.ratios.items()}
    blink = points0.copy()
    top, bottom = FEATURE_INDEX["right_eye_top"], FEATURE_INDEX["right_eye_bottom"]
    blink[[top, bottom], 1] = blink[[top, bottom], 1].mean()  # the eye's box collapses in this frame
    shift = blink[top, 1] - points0[top, 1]
    assert mapping.targets(blink)[top, 1] == pytest.approx(neutral[top, 1] - shift / 36)
    for name in before:
        np.testing.assert_array_equal(mapping.ratios[name], before[name])


def test_each_region_uses_its_own_ratio(neutral):
    points0 = project(neutral)
    mesh = neutral.copy()
    mesh[list(MOUTH), :2] = mesh[list(MOUTH), :2].mean(axis=0) + 2 * (mesh[list(MOUTH), :2] - mesh[list(MOUTH), :2].mean(axis=0))
    mapping = FeatureMapping.from_neutral(points0, mesh)
    np.testing.assert_allclose(mapping.ratios["mouth"], [2 / 40, 2 / 36])
    assert mapping.scale[list(RIGHT_EYE)] == pytest.approx(np.tile([1 / 40, 1 / 36], (4, 1)))
    moved = points0.copy()
    moved[:, 0] += 4
    assert mapping.targets(moved)[MOUTH[0], 0] - mesh[MOUTH[0], 0] == pytest.approx(8 / 40)
    assert mapping.targets(moved)[LEFT_EYE[0], 0] - mesh[LEFT_EYE[0], 0] == pytest.approx(4 / 40)
    iso = FeatureMapping.from_neutral(points0, neutral, isotropic=True)
    assert iso.ratios["face"][0] == iso.ratios["face"][1]


def test_targets_of_a_sequence_and_stabilized_points(neutral):
    points0 = project(neutral)
    mapping = FeatureMapping.from_neutral(points0, neutral)
    H = np.array([[1.01, 0.02, 5.0], [-0.01, 0.99, -3.0], [1e-5, 0, 1.0]])
    homogeneous = np.column_stack([points0, np.ones(48)]) @ H.T
    seen = homogeneous[:, :2] / homogeneous[:, 2:]
    np.testing.assert_allclose(stabilize_points(seen, H), points0, atol=1e-9)
    sequence = np.stack([points0, points0 + 1])
    assert mapping.targets(sequence).shape == (2, 48, 2)
    np.testing.assert_allclose(mapping.targets(sequence)[0], neutral[:, :2])


def test_flat_region_or_wrong_shapes_are_input_errors(neutral):
    points0 = project(neutral)
    flat = points0.copy()
    flat[list(RIGHT_EYE), 1] = 100.0
    with pytest.raises(InputError, match="right eye"):
        FeatureMapping.from_neutral(flat, neutral)
    with pytest.raises(InputError, match="feature_vertices"):
        FeatureMapping.from_neutral(points0, neutral[:40])


def test_head_pose_is_removed_with_the_face_shape_where_a_face_plane_homography_leaves_parallax(rig, neutral):
    from scipy.spatial.transform import Rotation

    from talkmesh.meshik.constraints import remove_head_pose

    def camera(yaw_deg, pitch_deg, roll_deg, shift):
        rotation = Rotation.from_euler("yxz", [yaw_deg, pitch_deg, roll_deg], degrees=True).as_matrix()
        flip = np.diag([40.0, -40.0])  # weak perspective, image y down
        return np.column_stack([flip @ rotation[:2], np.array([320.0, 260.0]) + shift])

    def image(cam, vertices):
        return np.column_stack([vertices, np.ones(len(vertices))]) @ cam.T

    # an expression that moves the lips in x and y only (the depth the mapping assumes), seen under head turns
    moved = neutral.copy()
    moved[list(MOUTH), :2] += np.random.default_rng(3).normal(0, 0.3, (len(MOUTH), 2))
    reference = camera(0, 0, 0, (0, 0))
    poses = [reference, camera(3, -2, 1, (8, -5)), camera(-3, 2, -2, (-6, 4))]
    points = np.stack([image(poses[0], neutral)] + [image(cam, moved) for cam in poses[1:]])
    stabilized = remove_head_pose(points, neutral)
    np.testing.assert_allclose(stabilized[0], points[0], atol=1e-9)
    np.testing.assert_allclose(stabilized[1:], np.stack([image(reference, moved)] * 2), atol=1e-6)
    # a homography fitted to the rigid points cannot do this: the lips stand in front of their plane
    import cv2

    from talkmesh.meshik.constraints import RIGID_POINTS
    homography, _ = cv2.findHomography(points[0, list(RIGID_POINTS)], points[1, list(RIGID_POINTS)], 0)
    planar = stabilize_points(points[1], homography)
    assert np.abs(planar[list(MOUTH)] - image(reference, moved)[list(MOUTH)]).max() > 0.5


def test_the_neutral_frame_is_the_first_unless_its_lips_are_apart_then_the_mouth_at_rest():
    from talkmesh.core.features import INNER_LIP_LOWER_MIDDLE, MOUTH_CORNERS
    from talkmesh.meshik.animate import choose_neutral_frame

    points = np.zeros((9, 48, 2))
    points[:, MOUTH_CORNERS[1], 0] = 50.0  # a mouth 50 px wide
    openings = np.array([1.0, 6.0, 3.5, 9.0, 0.2, 3.0, 8.0, 4.0, 3.2])
    points[:, INNER_LIP_LOWER_MIDDLE, 1] = openings
    assert choose_neutral_frame(points) == 0  # 1 px of 50 counts as closed
    points[0, INNER_LIP_LOWER_MIDDLE, 1] = 12.0  # the clip starts mid-word
    # the mouth at rest (a quarter of the frames as closed or more: 3.2 px), not the one frame it is pressed (0.2)
    assert choose_neutral_frame(points) == 8
    points[0, INNER_LIP_LOWER_MIDDLE, 1] = 3.0  # lips apart at rest, as in small video: the first frame is rest
    assert choose_neutral_frame(points) == 0


def test_perspective_head_finds_the_pose_and_takes_points_back_to_their_head_frame_depth(rig, neutral):
    from scipy.spatial.transform import Rotation

    from talkmesh.meshik.constraints import PerspectiveHead, camera_matrix

    camera = camera_matrix(30, (640, 480))
    flip = np.diag([1.0, -1.0, -1.0])  # the camera looks down the mesh's -z, image y down

    def pose(yaw_deg, pitch_deg, shift):
        rotation = flip @ Rotation.from_euler("yx", [yaw_deg, pitch_deg], degrees=True).as_matrix()
        return rotation, np.array([shift[0], shift[1], 55.0])

    def image(rotation, translation, vertices):
        in_camera = vertices @ rotation.T + translation
        pixels = in_camera @ camera.T
        return pixels[:, :2] / pixels[:, 2:]

    # the lips pushed 1.5 units towards the camera and moved across: an affine camera sees the push as x,y motion
    moved = neutral.copy()
    moved[list(MOUTH), 2] += 1.5
    moved[list(MOUTH), :2] += np.random.default_rng(5).normal(0, 0.2, (len(MOUTH), 2))
    poses = [pose(0, 0, (0, 0)), pose(3, -2, (1.0, -0.5)), pose(-2, 3, (-0.8, 0.6))]
    points = np.stack([image(*poses[0], neutral)] + [image(*p, moved) for p in poses[1:]])
    head = PerspectiveHead(points, neutral, camera)
    for frame, (rotation, translation) in enumerate(poses):
        np.testing.assert_allclose(head.rotations[frame], rotation, atol=1e-6)
        np.testing.assert_allclose(head.translations[frame], translation, atol=1e-4)
    np.testing.assert_allclose(head.head_xy(0, neutral[:, 2]), neutral[:, :2], atol=1e-6)
    np.testing.assert_allclose(head.head_xy(1, moved[:, 2]), moved[:, :2], atol=1e-5)
    # at the neutral depth, the push shows up as a false x,y motion of the lips
    assert np.abs(head.head_xy(1, neutral[:, 2])[list(MOUTH)] - moved[list(MOUTH), :2]).max() > 0.05


@pytest.mark.parametrize("fov", [0, 180, -5])
def test_a_field_of_view_outside_0_to_180_degrees_is_refused(fov):
    from talkmesh.meshik.constraints import camera_matrix

    with pytest.raises(InputError, match="field_of_view_deg"):
        camera_matrix(fov, (640, 480))


def test_points_no_head_pose_fits_are_refused_with_the_file_named(neutral):
    from talkmesh.meshik.constraints import PerspectiveHead, camera_matrix

    # the rigid points all on one spot: no pose in front of the camera makes the face that small
    points = np.full((2, 48, 2), 100.0)
    with pytest.raises(InputError, match="drive/clip/track.npz.*field_of_view_deg"):
        PerspectiveHead(points, neutral, camera_matrix(30, (640, 480)), where="drive/clip/track.npz")


def test_the_field_of_view_is_estimated_when_the_mesh_is_the_filmed_face(rig, neutral):
    from scipy.spatial.transform import Rotation

    from talkmesh.meshik.constraints import camera_matrix, estimate_field_of_view

    camera = camera_matrix(40, (640, 480))
    rng = np.random.default_rng(2)
    frames = []
    for yaw, pitch in rng.uniform(-3, 3, (12, 2)):
        rotation = np.diag([1.0, -1.0, -1.0]) @ Rotation.from_euler("yx", [yaw, pitch], degrees=True).as_matrix()
        pixels = (neutral @ rotation.T + [0.0, 0.0, 40.0]) @ camera.T
        frames.append(pixels[:, :2] / pixels[:, 2:] + rng.normal(0, 0.2, (48, 2)))
    assert estimate_field_of_view(np.stack(frames), neutral, (640, 480)) == pytest.approx(40, abs=2)
    # points that no pose of this mesh explains at any field of view
    assert estimate_field_of_view(np.full((3, 48, 2), 50.0), neutral, (640, 480)) is None
