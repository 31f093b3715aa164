"""The face landmark detector (dlib's iBUG-68 shape predictor mapped to the 48 points): the mapping, no face, the
points file it writes, and its distance on real GRID frames from points placed there by eye."""
import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from conftest import data_root

from talkmesh.core.errors import InputError
from talkmesh.core.features import FEATURE_INDEX, FEATURE_NAMES
from talkmesh.tracking import landmarks
from talkmesh.tracking.point_sets import load_points

EYE_POINTS = Path(__file__).parent / "data" / "grid_eye_points.json"

# Regions of the points placed by eye, for the per-region figures.
REGIONS = {
    "eye corners": ["right_eye_outer", "right_eye_inner", "left_eye_inner", "left_eye_outer"],
    "eyelids": ["right_eye_top", "right_eye_bottom", "left_eye_top", "left_eye_bottom"],
    "nose tip": ["nose_tip"],
    "lip corners": ["lip_outer_right_corner", "lip_outer_left_corner", "lip_inner_right_corner",
                    "lip_inner_left_corner"],
    "lip midlines": ["lip_outer_upper_middle", "lip_outer_lower_middle", "lip_inner_upper_middle",
                     "lip_inner_lower_middle"],
    "chin": ["chin"],
}
# Mean distance (px) from the points placed by eye, per region: measured on the ten frames (eye corners 2.32, lids
# 1.61, nose tip 1.46, lip corners 2.54, lip midlines 2.04, chin 2.77, all 2.13 px = 3.1% of the inter-ocular
# distance), with 0.5 px on top for the placements' own reading error on blurred edges.
TOLERANCE_PX = {"eye corners": 2.8, "eyelids": 2.1, "nose tip": 2.0, "lip corners": 3.0, "lip midlines": 2.5,
                "chin": 3.3, "all": 2.6}


def test_the_mapping_weighs_landmarks_to_one_and_mirrors_left_and_right():
    weights = landmarks.IBUG68_TO_POINTS
    assert weights.shape == (48, 68)
    np.testing.assert_allclose(weights.sum(axis=1), 1.0)
    # iBUG-68's left-right mirror of each landmark
    mirror = np.array([*range(16, -1, -1), *range(26, 16, -1), 27, 28, 29, 30, 35, 34, 33, 32, 31,
                       45, 44, 43, 42, 47, 46, 39, 38, 37, 36, 41, 40, 54, 53, 52, 51, 50, 49, 48, 59, 58, 57,
                       56, 55, 64, 63, 62, 61, 60, 67, 66, 65])
    for name in FEATURE_NAMES:
        other = name.replace("right", "@").replace("left", "right").replace("@", "left")
        if other != name and other in FEATURE_INDEX:
            np.testing.assert_allclose(weights[FEATURE_INDEX[name]][mirror], weights[FEATURE_INDEX[other]],
                                       err_msg=name)


def test_a_frame_without_a_face_is_an_input_error_naming_where_the_points_were_wanted():
    frame = np.full((240, 320, 3), 128, np.uint8)
    assert landmarks.detect_face_points(frame) is None
    with pytest.raises(InputError, match=r"drive\.talk: is null and the face detector .* found no face.*320x240"):
        landmarks.initial_points_automatic(frame, where="drive.talk")


def grid_frames():
    """The frames of tests/data/grid_eye_points.json and what was placed on them, or skip without the data."""
    root = data_root()
    if root is None:
        pytest.skip("real data not found (set TALKMESH_DATA)")
    frames = []
    for entry in json.loads(EYE_POINTS.read_text())["frames"]:
        capture = cv2.VideoCapture(str(root / entry["video"]))
        for _ in range(entry["frame"] + 1):
            ok, frame = capture.read()
            assert ok, entry["video"]
        assert list(frame.shape[1::-1]) == entry["image_size"]
        frames.append((entry, frame))
    return frames


@pytest.mark.data
def test_the_detector_is_within_a_measured_distance_of_points_placed_by_eye_on_real_frames():
    errors = {region: [] for region in REGIONS}
    for entry, frame in grid_frames():
        points = landmarks.detect_face_points(frame)
        assert points is not None, entry["clip"]
        placed = entry["points"]
        interocular = np.linalg.norm(np.subtract(placed["right_eye_outer"], placed["left_eye_outer"]))
        for region, names in REGIONS.items():
            for name in names:
                distance = np.linalg.norm(points[FEATURE_INDEX[name]] - placed[name])
                errors[region].append((distance, 100 * distance / interocular))
    everything = np.concatenate([np.array(values) for values in errors.values()])
    for region, values in [*errors.items(), ("all", everything)]:
        values = np.array(values)
        print(f"{region}: {values[:, 0].mean():.2f} px = {values[:, 1].mean():.2f} % of the inter-ocular distance "
              f"(worst {values[:, 0].max():.1f} px)")
        assert values[:, 0].mean() <= TOLERANCE_PX[region], region


@pytest.mark.data
def test_first_frame_points_are_written_with_the_frame_size_and_read_back(tmp_path):
    root = data_root()
    if root is None:
        pytest.skip("real data not found (set TALKMESH_DATA)")
    video = root / "video" / "grid_s1" / "video" / "bbaf3s.mpg"
    landmarks.write_first_frame_points(video, tmp_path / "points.json")
    written = json.loads((tmp_path / "points.json").read_text())
    assert written["image_size"] == [360, 288] and written["names"] == list(FEATURE_NAMES)
    points = load_points(tmp_path / "points.json")
    placed = json.loads(EYE_POINTS.read_text())["frames"][0]
    assert placed["clip"] == "bbaf3s" and placed["frame"] == 0
    # the first frame of bbaf3s is the first frame placed by eye
    for name in ("right_eye_outer", "left_eye_outer", "lip_outer_right_corner", "lip_outer_left_corner"):
        assert np.linalg.norm(points[FEATURE_INDEX[name]] - placed["points"][name]) < 4.0, name


def write_noise_video(path, size, count=3):
    """A short lossless video of random grey frames, ``size`` = (width, height)."""
    from talkmesh.io.video import VideoWriter

    rng = np.random.default_rng(0)
    with VideoWriter(path, fps=25, size=size, lossless=True) as writer:
        for _ in range(count):
            writer.write(np.repeat(rng.integers(0, 255, (size[1], size[0], 1), np.uint8), 3, axis=2))
    return path


@pytest.mark.parametrize("kind", ["image_size entry", "points off the frame"])
def test_a_points_file_for_another_frame_size_is_refused_naming_both_and_nothing_is_written(tmp_path, kind):
    from talkmesh.tracking.clips import track_video

    video = write_noise_video(tmp_path / "small.mkv", (160, 120))
    points = np.column_stack([np.linspace(100, 300, 48), np.linspace(80, 250, 48)])  # a 360x288 face
    if kind == "image_size entry":
        points = points / 3  # inside 160x120, but the file says what it was made for
        value = {"points": points.tolist(), "image_size": [360, 288]}
        message = r"points\.json: holds points for a 360x288 frame, not the 160x120 frame of .*small\.mkv"
    else:
        value = {"points": points.tolist()}
        message = r"points\.json: has \d+ points outside the 160x120 frame of .*small\.mkv.*another frame size"
    (tmp_path / "points.json").write_text(json.dumps(value))
    with pytest.raises(InputError, match=message):
        track_video(video, tmp_path / "out" / "track.npz", points_path=tmp_path / "points.json")
    assert not (tmp_path / "out").exists()


@pytest.mark.data
def test_a_drive_video_of_another_size_than_the_corpus_gets_its_first_points_from_the_detector(tmp_path):
    from talkmesh.io.video import VideoReader, VideoWriter
    from talkmesh.tracking.clips import track_video

    root = data_root()
    if root is None:
        pytest.skip("real data not found (set TALKMESH_DATA)")
    corpus = root / "video" / "grid_s1" / "video" / "bbaf3s.mpg"
    (tmp_path / "corpus_points.json").write_text(json.dumps({"points": np.zeros((48, 2)).tolist()}))
    drive = tmp_path / "drive.mkv"  # 8 frames of another clip, enlarged to 540x432
    with VideoWriter(drive, fps=25, size=(540, 432), lossless=True) as writer:
        for index, _, frame in VideoReader(root / "video" / "grid_s1" / "video" / "pgwe7s.mpg"):
            if index == 8:
                break
            writer.write(cv2.resize(frame, (540, 432), interpolation=cv2.INTER_CUBIC))
    track_video(drive, tmp_path / "track.npz", reference_video=corpus,
                reference_points_path=tmp_path / "corpus_points.json")
    first = np.load(tmp_path / "track.npz")["points"][0]
    # the detector's points, not the (zero) corpus points carried over
    interocular = landmarks.interocular_px(first)
    assert 1.3 * 60 < interocular < 1.7 * 75  # a GRID face (60-75 px between the eye corners) enlarged 1.5x
    assert first[FEATURE_INDEX["right_eye_outer"], 0] < first[FEATURE_INDEX["nose_tip"], 0] \
        < first[FEATURE_INDEX["left_eye_outer"], 0]
