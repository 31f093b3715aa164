"""Perspective normalization: homography fitting, head masks, motion estimation and jitter, synthetic and GRID."""

import cv2
import numpy as np
import pytest
from conftest import real_data

from talkmesh.core.errors import InputError
from talkmesh.corpus import face_regions, stabilize
from talkmesh.corpus import homography as homography_fit
from talkmesh.studio.textures import noise_texture

SIZE = (320, 240)


def textured_image(seed, size=SIZE):
    """Multi-octave blurred noise, (h, w) uint8."""
    return noise_texture(seed, size, octaves=6, blur_px=1.2, grey_range=(25, 225))


def random_homography(rng, size=SIZE):
    """Small head-like motion about the image centre: ±3°, ±10 px, ±3 % scale, perspective ~5e-5."""
    width, height = size
    angle = np.deg2rad(rng.uniform(-2, 2))
    scale = 1 + rng.uniform(-0.02, 0.02)
    similarity = np.array([[scale * np.cos(angle), -scale * np.sin(angle), 0],
                           [scale * np.sin(angle), scale * np.cos(angle), 0], [0, 0, 1]])
    centre = np.array([[1, 0, width / 2], [0, 1, height / 2], [0, 0, 1.0]])
    perspective = np.eye(3)
    perspective[2, :2] = rng.uniform(-5e-5, 5e-5, 2)
    translation = np.eye(3)
    translation[:2, 2] = rng.uniform(-6, 6, 2)
    homography = translation @ centre @ similarity @ perspective @ np.linalg.inv(centre)
    return homography / homography[2, 2]


MOUTH_BOX = (130, 160, 190, 200)  # x0, y0, x1, y1: the non-rigid blob lives here


def rigid_mask():
    """Most of the frame, without the mouth box and a 12 px margin around it, nor a border band."""
    mask = np.zeros(SIZE[::-1], bool)
    mask[30:210, 45:275] = True
    x0, y0, x1, y1 = MOUTH_BOX
    mask[y0 - 12:y1 + 12, x0 - 12:x1 + 12] = False
    return mask


def synthetic_sequence(seed=0, frame_count=6, nonrigid=False, background=False):
    """Frames of a textured plane moved by known homographies, (T, h, w) uint8, and the truth (T, 3, 3).

    Frame t is the texture seen through ``p_t = H_t p_ref``; frame 0 is the texture itself. With
    ``nonrigid`` a bright blob in the mouth box (reference coordinates) changes size and place every frame;
    with ``background`` a border band of the frame (outside the mask however the head moves) is replaced
    by a second texture sliding sideways.
    """
    rng = np.random.default_rng(seed)
    texture = textured_image(seed)
    scenery = textured_image(seed + 100, (SIZE[0] + 80, SIZE[1]))
    # Head-like motion: smooth, from the identity to a random pose.
    poses = [random_homography(rng) for _ in range(2)]
    weights = np.linspace(0, 1, frame_count)
    truths = [np.eye(3) + weight * (poses[0] - np.eye(3)) + weight * (1 - weight) * (poses[1] - np.eye(3))
              for weight in weights]
    outside = np.ones(SIZE[::-1], bool)
    outside[8:-8, 12:-12] = False
    frames = []
    for index, truth in enumerate(truths):
        face = texture.copy()
        if nonrigid:  # drawn on the face, so it moves with the head and changes shape, like a mouth
            x0, y0, x1, y1 = MOUTH_BOX
            centre = (int(rng.uniform(x0 + 15, x1 - 15)), int(rng.uniform(y0 + 10, y1 - 10)))
            cv2.ellipse(face, centre, (int(rng.uniform(8, 20)), int(rng.uniform(4, 12))), 0, 0, 360, 250, -1)
        frame = cv2.warpPerspective(face, truth, SIZE, flags=cv2.INTER_CUBIC, borderMode=cv2.BORDER_REFLECT)
        if background:
            shift = 6 * index
            frame[outside] = scenery[:, shift:shift + SIZE[0]][outside]
        frames.append(frame)
    return np.array(frames), np.array(truths)


# ------------------------------------------------------------------------------------------------------
# fit_homography


def test_fit_homography_recovers_exact_correspondences():
    rng = np.random.default_rng(1)
    truth = random_homography(rng)
    src = rng.uniform([0, 0], SIZE, (200, 2))
    dst = cv2.perspectiveTransform(src[None], truth)[0]
    estimated = homography_fit.fit_homography(src, dst)
    assert estimated[2, 2] == 1.0
    assert np.abs(cv2.perspectiveTransform(src[None], estimated)[0] - dst).max() < 1e-8


def test_fit_homography_refines_noisy_correspondences_to_the_least_squares_optimum():
    rng = np.random.default_rng(2)
    truth = random_homography(rng)
    src = rng.uniform([0, 0], SIZE, (400, 2))
    dst = cv2.perspectiveTransform(src[None], truth)[0] + rng.normal(0, 0.5, (400, 2))
    estimated = homography_fit.fit_homography(src, dst)
    opencv = cv2.findHomography(src, dst, 0)[0]  # DLT + 10 LM iterations on the same error

    def error(homography):
        return ((cv2.perspectiveTransform(src[None], homography)[0] - dst) ** 2).sum()
    assert error(estimated) <= error(opencv) * (1 + 1e-9)
    assert homography_fit.corner_error_px(np.array([np.eye(3), estimated]), np.array([np.eye(3), truth]), SIZE)[1] < 0.2


@pytest.mark.parametrize("robust", ["huber", "tukey"])
def test_robust_fit_ignores_gross_outliers(robust):
    rng = np.random.default_rng(3)
    truth = random_homography(rng)
    src = rng.uniform([0, 0], SIZE, (300, 2))
    dst = cv2.perspectiveTransform(src[None], truth)[0] + rng.normal(0, 0.05, (300, 2))
    dst[:60] += rng.normal(0, 20, (60, 2))
    pair = lambda homography: homography_fit.corner_error_px(np.array([np.eye(3), homography]),
                                                        np.array([np.eye(3), truth]), SIZE)[1]
    assert pair(homography_fit.fit_homography(src, dst, robust=robust)) < 0.05
    assert pair(homography_fit.fit_homography(src, dst)) > 0.5


def test_weights_select_the_correspondences_that_count():
    rng = np.random.default_rng(4)
    truth = random_homography(rng)
    src = rng.uniform([0, 0], SIZE, (100, 2))
    dst = cv2.perspectiveTransform(src[None], truth)[0]
    dst[:20] += 15.0
    weights = np.ones(100)
    weights[:20] = 0
    estimated = homography_fit.fit_homography(src, dst, weights=weights)
    assert np.abs(cv2.perspectiveTransform(src[20:][None], estimated)[0] - dst[20:]).max() < 1e-6


# ------------------------------------------------------------------------------------------------------
# sizes and metrics


def test_scale_homographies_maps_pixel_centres_between_sizes():
    rng = np.random.default_rng(5)
    small = random_homography(rng)
    full = homography_fit.scale_homographies(small, SIZE, (640, 480))
    points = rng.uniform([0, 0], SIZE, (20, 2))
    to_full = lambda p: (p + 0.5) * 2 - 0.5
    mapped_small = cv2.perspectiveTransform(points[None], small)[0]
    assert np.allclose(cv2.perspectiveTransform(to_full(points)[None], full)[0], to_full(mapped_small))
    assert np.allclose(homography_fit.scale_homographies(full, (640, 480), SIZE), small)


def test_corner_error_compares_motion_relative_to_frame_zero():
    shift = np.eye(3)
    shift[0, 2] = 0.3
    truth = np.array([np.eye(3), np.eye(3)]) @ np.diag([1.1, 1.1, 1.0])  # a constant pose: no motion
    assert np.allclose(homography_fit.corner_error_px(np.array([np.eye(3), np.eye(3)]), truth, SIZE), 0)
    assert np.allclose(homography_fit.corner_error_px(np.array([np.eye(3), shift]), np.array([np.eye(3)] * 2), SIZE),
                       [0, 0.3])


def test_stabilize_frame_with_the_true_homography_restores_the_reference():
    frames, truths = synthetic_sequence(seed=6, frame_count=2)
    still = stabilize.stabilize_frame(frames[1], truths[1])
    inner = rigid_mask()
    assert np.abs(still.astype(float) - frames[0])[inner].mean() < 2.0
    assert np.abs(frames[1].astype(float) - frames[0])[inner].mean() > 20.0


# ------------------------------------------------------------------------------------------------------
# estimate_head_motion


def test_stabilize_recovers_known_homographies():
    frames, truths = synthetic_sequence(seed=7)
    motion = stabilize.estimate_head_motion(iter(frames), rigid_mask())
    assert motion.homographies.shape == (len(frames), 3, 3)
    errors = homography_fit.corner_error_px(motion.homographies, truths, SIZE)
    assert errors.max() < 0.1, errors


def test_stabilize_ignores_masked_nonrigid_mouth_and_moving_background():
    frames, truths = synthetic_sequence(seed=8, nonrigid=True, background=True)
    motion = stabilize.estimate_head_motion((frame for frame in frames), rigid_mask())
    errors = homography_fit.corner_error_px(motion.homographies, truths, SIZE)
    assert errors.max() < 0.1, errors


def test_stabilize_resizes_frames_to_the_analysis_size():
    frames, truths = synthetic_sequence(seed=9, frame_count=3)
    large = [cv2.resize(frame, (640, 480), interpolation=cv2.INTER_CUBIC) for frame in frames]
    motion = stabilize.estimate_head_motion(large, rigid_mask())
    assert homography_fit.corner_error_px(motion.homographies, truths, SIZE).max() < 0.15
    assert motion.residuals[0] == 0 and motion.residuals[1:].max() < 5.0


def test_rigid_point_jitter_is_small_on_stabilized_frames():
    frames, truths = synthetic_sequence(seed=10, frame_count=4)
    mask = rigid_mask()
    stills = [stabilize.stabilize_frame(frame, truth) for frame, truth in zip(frames, truths)]
    assert stabilize.rigid_point_jitter_px(frames[0], frames[1:], mask) > 2.0
    assert stabilize.rigid_point_jitter_px(frames[0], stills[1:], mask) < 0.1


def test_a_diverging_fit_is_detected_and_not_chained_on():
    frames, truths = synthetic_sequence(seed=11, frame_count=9)
    frames = frames.copy()
    frames[3] = textured_image(99)  # another scene: a fit to it is wrong, whatever its shape
    centre = np.array([[0.4, 0, 0.6 * SIZE[0] / 2], [0, 0.4, 0.6 * SIZE[1] / 2], [0, 0, 1.0]])
    frames[4] = cv2.warpPerspective(frames[4], centre, SIZE, borderMode=cv2.BORDER_REFLECT)  # shrunk to 0.4
    motion = stabilize.estimate_head_motion(iter(frames), rigid_mask())
    assert list(np.flatnonzero(motion.diverged)) == [3, 4]
    assert np.allclose(motion.homographies[3], motion.homographies[2])  # kept, not fitted on
    assert np.allclose(motion.homographies[4], motion.homographies[2])
    box = np.array([[45, 30], [274, 30], [274, 209], [45, 209]], float)
    assert all(stabilize.plausible_homography(homography, box, SIZE) for homography in motion.homographies)
    good = [0, 1, 2, 5, 6, 7, 8]  # the frames after them are registered from the last good motion, correctly
    errors = homography_fit.corner_error_px(motion.homographies[good], truths[good], SIZE)
    assert errors.max() < 0.1, errors


def test_a_single_video_is_never_anchored_anew_after_diverging_frames():
    """Three frames in a row of another scene (a hand before the face): the frames after are fitted against the
    reference again, not against one of theirs registered by a similarity."""
    frames, truths = synthetic_sequence(seed=11, frame_count=10)
    frames = frames.copy()
    frames[3:6] = [textured_image(99), textured_image(98), textured_image(97)]
    motion = stabilize.estimate_head_motion(iter(frames), rigid_mask())
    assert list(np.flatnonzero(motion.diverged)) == [3, 4, 5]
    good = [0, 1, 2, 6, 7, 8, 9]
    errors = homography_fit.corner_error_px(motion.homographies[good], truths[good], SIZE)
    assert errors.max() < 0.1, errors


def test_implausible_motions_are_told_from_a_head_s():
    box = np.array([[45, 30], [274, 30], [274, 209], [45, 209]], float)
    rng = np.random.default_rng(3)
    assert all(stabilize.plausible_homography(random_homography(rng), box, SIZE) for _ in range(20))
    shear = np.array([[1.0, 0.4, 0], [0, 1.0, 0], [0, 0, 1.0]])
    folded = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, -0.005, 1.0]])
    for motion in (np.diag([0.4, 0.4, 1.0]), np.diag([2.0, 2.0, 1.0]), shear, folded, np.full((3, 3), np.nan),
                   np.array([[1.0, 0, 900], [0, 1.0, 0], [0, 0, 1.0]])):
        assert not stabilize.plausible_homography(motion, box, SIZE), motion
    scale, anisotropy = stabilize.homography_scale_shear(np.stack([np.diag([0.4, 0.4, 1.0]), shear]))
    assert np.allclose(scale, [0.4, 1.0]) and anisotropy[0] == pytest.approx(1.0) and anisotropy[1] > 1.4


def take_pair():
    """Two takes of five frames of the same face, (10,) frames and their truths (10, 3, 3): in the second the head
    is elsewhere (12 px, 1.5 % larger) and a little brighter, its first frame moved by a similarity alone."""
    first, first_truths = synthetic_sequence(seed=12, frame_count=5)
    offset = np.array([[1.015, 0, 12.0 - 0.015 * SIZE[0] / 2], [0, 1.015, -7.0 - 0.015 * SIZE[1] / 2], [0, 0, 1.0]])
    second_truths = np.array([truth @ offset for truth in first_truths])
    texture = textured_image(12)
    second = [np.clip(cv2.warpPerspective(texture, truth, SIZE, flags=cv2.INTER_CUBIC,
                                          borderMode=cv2.BORDER_REFLECT).astype(int) + 6, 0, 255).astype(np.uint8)
              for truth in second_truths]
    return list(first) + second, np.concatenate([first_truths, second_truths])


def test_each_take_is_registered_to_the_reference_afresh():
    frames, truths = take_pair()
    motion = stabilize.estimate_head_motion(iter(frames), rigid_mask(), clip_starts=[0, 5])
    assert not motion.diverged.any()
    # the second take's first frame by a similarity (the truth there is one), the rest by homographies
    errors = homography_fit.corner_error_px(motion.homographies, truths, SIZE, box=(45, 30, 274, 209))
    assert errors.max() < 0.15, errors
    jitter = stabilize.frame_to_frame_jitter_px([stabilize.stabilize_frame(frame, homography) for frame, homography
                                                 in zip(frames, motion.homographies)], rigid_mask(), [0, 5])
    assert len(jitter) == 8 and jitter.max() < 0.1  # no step across the two takes


def test_a_take_that_starts_grey_is_anchored_at_its_first_frame_with_texture():
    """A video decoded from mid-stream starts with grey frames (GRID's lrarzn): they cannot anchor the take."""
    frames, truths = take_pair()
    grey = np.full_like(frames[0], 128)
    frames = frames[:5] + [grey, grey] + frames[5:]
    truths = np.concatenate([truths[:5], truths[4:5], truths[4:5], truths[5:]])
    motion = stabilize.estimate_head_motion(iter(frames), rigid_mask(), clip_starts=[0, 5])
    assert list(np.flatnonzero(motion.diverged)) == [5, 6]
    assert np.allclose(motion.homographies[6], motion.homographies[4])  # the previous frame's motion kept
    good = [0, 1, 2, 3, 4, 7, 8, 9, 10, 11]
    errors = homography_fit.corner_error_px(motion.homographies[good], truths[good], SIZE, box=(45, 30, 274, 209))
    assert errors.max() < 0.15, errors


def test_a_take_anchored_on_a_wrong_frame_is_anchored_again():
    """Another scene as a take's first frame: its frames diverge against it, and the take is anchored anew."""
    frames, truths = take_pair()
    frames = frames[:5] + [textured_image(99)] + frames[5:]
    truths = np.concatenate([truths[:5], truths[4:5], truths[5:]])
    motion = stabilize.estimate_head_motion(iter(frames), rigid_mask(), clip_starts=[0, 5])
    assert list(np.flatnonzero(motion.diverged)) == [6, 7, 9]  # 3 of the take's 5 frames: frame 10 anchors it
    errors = homography_fit.corner_error_px(motion.homographies, truths, SIZE, box=(45, 30, 274, 209))
    assert errors[:5].max() < 0.1 and errors[10] < 1.0, errors  # frame 10 anchors by a similarity, truth is not one
    assert errors[8] > 5.0  # before, chained on the wrong anchor


def test_empty_video_raises_input_error():
    with pytest.raises(InputError, match="no frames"):
        stabilize.estimate_head_motion(iter([]), rigid_mask(), source="clip.mp4")


# ------------------------------------------------------------------------------------------------------
# head_mask and crops


def test_head_mask_without_a_face_says_how_to_set_the_mask():
    blank = np.full((240, 320, 3), 128, np.uint8)
    with pytest.raises(InputError) as error:
        face_regions.head_mask(blank, source="corpus.mp4")
    message = str(error.value)
    assert "corpus.mp4" in message and "no face" in message and "stabilize.mask" in message


def test_head_mask_override_keeps_forehead_and_nose_and_drops_eyes_and_mouth():
    blank = np.full((240, 320, 3), 128, np.uint8)
    face = [100, 60, 220, 200]  # in a 640x480 video: scaled by one half
    mask = face_regions.head_mask(blank, override=[200, 120, 440, 400], override_size=(640, 480))
    assert mask.shape == (240, 320)
    assert mask[65, 160] and mask[145, 160]  # forehead, nose
    left_eye = (int(60 + 0.36 * 140), int(100 + 0.3 * 120))
    assert not mask[left_eye]
    assert not mask[int(60 + 0.85 * 140), 160]  # mouth
    assert not mask[:, :face[0]].any() and not mask[face[3]:].any()  # background


def test_head_mask_override_with_explicit_exclusions():
    blank = np.zeros((100, 100, 3), np.uint8)
    mask = face_regions.head_mask(blank, override={"face": [10, 10, 90, 90], "exclude": [[40, 20, 60, 40]]})
    assert not mask[30, 50] and mask[30, 35]


def test_malformed_override_raises_input_error():
    with pytest.raises(InputError, match="stabilize.mask"):
        face_regions.head_mask(np.zeros((100, 100, 3), np.uint8), override=[1, 2, 3])


def test_mouth_box_is_the_lower_face_and_crops_inside_the_image():
    box = face_regions.mouth_box([100, 50, 220, 170], image_size=(240, 160))
    assert box[1] > 50 + 0.5 * 120 and box[3] == 160
    assert 100 < box[0] < box[2] < 220
    crop = face_regions.crop_box(np.zeros((160, 240)), box)
    assert crop.shape == (box[3] - box[1], box[2] - box[0])


# ------------------------------------------------------------------------------------------------------
# GRID data


def grid_clips():
    clips = sorted(real_data("video", "grid").glob("*.mpg"))
    assert clips, "no GRID clips (.mpg) in the real data's video/grid/"
    return clips


def read_frames(path, size=SIZE, limit=None):
    capture = cv2.VideoCapture(str(path))
    frames = []
    while limit is None or len(frames) < limit:
        ok, frame = capture.read()
        if not ok:
            break
        frames.append(cv2.resize(frame, size, interpolation=cv2.INTER_AREA))
    capture.release()
    return frames


@pytest.mark.data
def test_head_mask_finds_a_face_in_every_grid_clip():
    for path in grid_clips():
        first = read_frames(path, limit=1)[0]
        mask = face_regions.head_mask(first, source=path)
        face = face_regions.detect_face(first)
        assert mask.sum() > 2000, path
        assert face[0] > 20 and face[2] < 300, path  # a face-sized box, not the frame


@pytest.mark.data
def test_stabilization_reduces_rigid_point_jitter_on_grid():
    report = []
    for path in grid_clips():
        frames = read_frames(path)
        mask = face_regions.head_mask(frames[0], source=path)
        motion = stabilize.estimate_head_motion(iter(frames), mask, source=path.name)
        stills = [stabilize.stabilize_frame(frame, homography)
                  for frame, homography in zip(frames, motion.homographies)]
        raw = stabilize.rigid_point_jitter_px(frames[0], frames[1:], mask)
        stable = stabilize.rigid_point_jitter_px(frames[0], stills[1:], mask)
        report.append((path.name, raw, stable))
    for name, raw, stable in report:
        print(f"{name}: unstabilized {raw:.3f} px, stabilized {stable:.3f} px")
    raw_mean, stable_mean = np.mean([row[1] for row in report]), np.mean([row[2] for row in report])
    print(f"mean over {len(report)} clips: unstabilized {raw_mean:.3f} px, stabilized {stable_mean:.3f} px")
    assert all(stable < raw for _, raw, stable in report)
    assert stable_mean < 0.3
