"""The 48-point tracker: sub-pixel accuracy on known motion, forward-backward rejection, keyframe correction,
streaming, bad inputs, and accuracy on a studio render against its truth."""
import json

import cv2
import numpy as np
import pytest
from conftest import real_data

from talkmesh.core.errors import InputError
from talkmesh.core.features import FEATURE_INDEX, INNER_LIP
from talkmesh.studio.textures import noise_texture
from talkmesh.tracking import landmarks, point_sets, tracker

SIZE = (320, 240)


def textured_image(seed, size=(480, 400)):
    """Multi-octave blurred noise, (h, w) uint8."""
    return noise_texture(seed, size)



def motion(index):
    """Affine (2, 3) from the texture to frame ``index``: smooth sub-pixel drift, a little rotation and zoom."""
    angle = np.radians(1.5 * np.sin(index / 9))
    scale = 1 + 0.02 * np.sin(index / 13)
    shift = np.array([-80 + 6 * np.sin(index / 7) + 0.37 * index, -80 + 4 * np.cos(index / 11)])
    centre = np.array([240.0, 200.0])
    rotation = scale * np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    return np.column_stack([rotation, centre + shift - rotation @ centre])


def apply(affine, points):
    return points @ affine[:, :2].T + affine[:, 2]


@pytest.fixture(scope="module")
def sequence():
    """40 BGR frames of a textured plane under known motion, and the true 48 points in each."""
    texture = textured_image(3)
    rng = np.random.default_rng(1)
    points_texture = np.column_stack([rng.uniform(150, 330, 48), rng.uniform(130, 270, 48)])
    frames, truth = [], []
    for index in range(40):
        affine = motion(index)
        frame = cv2.warpAffine(texture, affine, SIZE, flags=cv2.INTER_CUBIC, borderMode=cv2.BORDER_REFLECT)
        frames.append(cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR))
        truth.append(apply(affine, points_texture))
    return frames, np.stack(truth)


def errors(result, truth):
    return np.linalg.norm(result.points - truth, axis=2)


def test_tracks_known_motion_to_sub_pixel_accuracy(sequence):
    frames, truth = sequence
    result = tracker.track_points(frames, truth[0])
    error = errors(result, truth)
    assert result.points.shape == (40, 48, 2) and result.flags.shape == (40, 48)
    assert result.fb_error_px.shape == (40, 48)
    full = np.setdiff1d(np.arange(48), sorted(point_sets.BOUNDARY_SIDES))
    # affine alignment with the first frame follows the 1.5 degree rotation and 2 % zoom, on full windows and
    # on one-sided ones alike (measured 0.025 px mean, 0.049 px 95th percentile on full windows; 0.028 px overall)
    assert error[:, full].mean() < 0.04 and np.percentile(error[:, full], 95) < 0.08
    assert error.mean() < 0.045 and np.percentile(error, 95) < 0.1
    assert result.status.all()
    # no drift: the last frames are as good as the average
    assert error[-10:].mean() < 0.045


def test_forward_backward_check_flags_points_under_an_occluding_patch(sequence):
    frames, truth = sequence
    rng = np.random.default_rng(5)
    occluded_frames = range(15, 19)
    centre = truth[15].mean(axis=0)
    frames = [frame.copy() for frame in frames]
    x0, y0 = int(centre[0]) - 30, int(centre[1]) - 30
    for index in occluded_frames:  # a patch of fresh noise, different in every frame
        frames[index][y0:y0 + 60, x0:x0 + 60] = rng.integers(0, 255, (60, 60, 1), dtype=np.uint8)
    result = tracker.track_points(frames, truth[0])
    full = np.isin(np.arange(48), sorted(point_sets.BOUNDARY_SIDES), invert=True)
    # (a one-sided window whose side lies outside the patch rightly keeps tracking)
    inside = lambda t: (np.abs(truth[t] - centre).max(axis=1) < 14) & full
    flagged = (result.flags & (point_sets.DENSE | point_sets.LOST)) != 0
    error = errors(result, truth)
    for index in occluded_frames:  # flagged, or (a window straddling the patch's edge) still on track
        assert flagged[index][inside(index)].mean() >= 0.5
    assert not flagged[5:14].any()
    # points away from the patch stay accurate, and the occluded ones recover within a few pixels
    away = np.abs(truth[16] - centre).max(axis=1) > 50
    assert errors(result, truth)[16][away & full].max() < 0.2
    assert errors(result, truth)[-1].mean() < 1.0


def test_keyframe_corrections_pull_the_error_to_zero_at_keyframes(sequence):
    frames, truth = sequence
    rng = np.random.default_rng(2)
    wrong_start = truth[0] + rng.normal(0, 1.5, (48, 2))  # a careless first click: the track carries it along
    plain = errors(tracker.track_points(frames, wrong_start), truth)
    corrections = {0: wrong_start, 20: truth[20], 39: truth[39]}
    corrected = tracker.track_points(frames, wrong_start, corrections=corrections)
    error = errors(corrected, truth)
    assert error[20].max() == 0 and error[39].max() == 0
    np.testing.assert_array_equal(corrected.keyframes, [0, 20, 39])
    assert (corrected.flags[20] & point_sets.KEYFRAME).all()
    # the blend shrinks linearly towards the correct keyframe
    assert error[15].mean() < 0.4 * plain[15].mean()
    assert error[25:39].mean() < 0.1 * plain[25:39].mean()
    assert error[5].mean() > error[10].mean() > error[15].mean()


def test_streams_a_one_pass_iterator_with_corrections(sequence):
    frames, truth = sequence
    listed = tracker.track_points(frames, truth[0], corrections={30: truth[30]})
    streamed = tracker.track_points(iter(frames), truth[0], corrections={30: truth[30]})
    np.testing.assert_allclose(streamed.points, listed.points)
    tuples = tracker.track_points(((i, i / 30, f) for i, f in enumerate(frames)), truth[0])
    assert errors(tuples, truth).mean() < 0.12


def write_clip(path, frames):
    """``frames`` as a lossless video file at ``path``."""
    from talkmesh.io.video import VideoWriter
    with VideoWriter(path, fps=30, size=SIZE, lossless=True) as writer:
        for frame in frames:
            writer.write(frame)
    return path


def test_reads_a_video_file(tmp_path, sequence):
    frames, truth = sequence
    path = write_clip(tmp_path / "clip.mkv", frames[:10])
    result = tracker.track_points(path, truth[0])
    assert errors(result, truth[:10]).mean() < 0.12


def test_track_video_takes_a_known_head_motion_and_refuses_one_of_another_length(tmp_path, sequence):
    from talkmesh.tracking.clips import track_video
    frames, truth = sequence
    video = write_clip(tmp_path / "corpus.mkv", frames[:10])
    (tmp_path / "points.json").write_text(json.dumps(truth[0].tolist()))
    shift = np.repeat(np.eye(3)[None], 10, axis=0)
    shift[:, 0, 2] = np.arange(10)  # the head moves one analysis pixel a frame, two at the video's size
    np.savez(tmp_path / "head_motion.npz", homographies=shift, analysis_size=np.array(SIZE) // 2)
    track_video(video, tmp_path / "track.npz", points_path=tmp_path / "points.json",
                head_motion_path=tmp_path / "head_motion.npz")
    with np.load(tmp_path / "track.npz") as result:
        np.testing.assert_allclose(result["homographies"][:, 0, 2], 2.0 * np.arange(10))
        np.testing.assert_allclose(result["stabilized_points"][..., 0], result["points"][..., 0]
                                   - 2.0 * np.arange(10)[:, None])
    np.savez(tmp_path / "short_motion.npz", homographies=shift[:9], analysis_size=np.array(SIZE) // 2)
    with pytest.raises(InputError, match=r"short_motion\.npz.*9 frames.*head motion again") as error:
        track_video(video, tmp_path / "again.npz", points_path=tmp_path / "points.json",
                    head_motion_path=tmp_path / "short_motion.npz")
    assert error.value.stale == str(tmp_path / "short_motion.npz")  # the workflow layer adds the rule to rerun
    assert not (tmp_path / "again.npz").exists()


def test_lost_tracks_name_the_video_and_frame_and_suggest_corrections(sequence):
    frames, truth = sequence
    rng = np.random.default_rng(0)
    cut = [frame if i < 12 else cv2.cvtColor(textured_image(100 + i, SIZE), cv2.COLOR_GRAY2BGR)
           for i, frame in enumerate(frames)]
    with pytest.raises(InputError, match=r"interview\.mp4.*frame 1[2-9].*tracking\.corrections"):
        tracker.track_points(cut, truth[0], name="interview.mp4")
    blank = [frame if i < 8 else np.full_like(frame, 128) for i, frame in enumerate(frames)]
    with pytest.raises(InputError, match=r"frame 8.*tracking\.corrections"):
        tracker.track_points(blank, truth[0], name="interview.mp4")
    leaving = truth[0].copy()
    leaving[0] = (SIZE[0] - 1.5, 100)
    shifted = [np.roll(frame, 3 * i, axis=1) for i, frame in enumerate(frames)]
    with pytest.raises(InputError, match=r"left the 320x240 image"):
        tracker.track_points(shifted, leaving, name="interview.mp4")
    del rng


def test_corrections_past_the_end_and_bad_corrections_are_input_errors(sequence):
    frames, truth = sequence
    with pytest.raises(InputError, match="tracking.corrections.*frame 99"):
        tracker.track_points(frames[:10], truth[0], corrections={99: truth[0]})
    with pytest.raises(InputError, match=r"tracking.corrections\[5\].*47 points"):
        tracker.track_points(frames[:10], truth[0], corrections={5: truth[0][:47]})


def test_load_points_reads_both_layouts_and_rejects_bad_files(tmp_path):
    points = np.arange(96, dtype=float).reshape(48, 2) + 0.25
    (tmp_path / "a.json").write_text(json.dumps({"names": [], "points": points.tolist()}))
    (tmp_path / "b.json").write_text(json.dumps(points.tolist()))
    np.testing.assert_array_equal(point_sets.load_points(tmp_path / "a.json"), points)
    np.testing.assert_array_equal(point_sets.load_points(tmp_path / "b.json"), points)
    (tmp_path / "short.json").write_text(json.dumps({"points": points[:40].tolist()}))
    with pytest.raises(InputError, match=r"short\.json: has 40 points, the tracker needs 48"):
        point_sets.load_points(tmp_path / "short.json")
    (tmp_path / "nan.json").write_text(json.dumps({"points": points.tolist()}).replace("2.25", "NaN", 1))
    with pytest.raises(InputError, match=r"nan\.json: .*NaN"):
        point_sets.load_points(tmp_path / "nan.json")
    (tmp_path / "text.json").write_text("x y\n1 2\n")
    with pytest.raises(InputError, match=r"text\.json: is not valid JSON"):
        point_sets.load_points(tmp_path / "text.json")
    with pytest.raises(InputError, match="does not exist"):
        point_sets.load_points(tmp_path / "missing.json")


def render_take(rig, seed, count):
    """The first ``count`` frames of a 640x480 studio take of one sentence (BGR), and their true points."""
    from talkmesh.studio import performance
    from talkmesh.studio.film import Filming

    camera = performance.studio_camera(640, 480)
    truth = performance.perform(rig, performance.speak(["Bob bought a big map."]), camera, seed=seed)
    return list(Filming(rig, truth, camera, seed=seed).frames(0, count)), truth["points"][:count]


@pytest.fixture(scope="module")
def studio_take(rig):
    """40 frames of a 640x480 studio render of one sentence, with the true points."""
    return render_take(rig, seed=4, count=40)


def test_tracks_a_studio_render_within_half_a_pixel_without_drift(studio_take):
    frames, truth = studio_take
    result = tracker.track_points(frames, truth[0])
    error = errors(result, truth)
    inner = list(INNER_LIP)
    others = np.setdiff1d(np.arange(48), inner)
    # measured 0.19 px overall, 0.17 px without the inner lips, 0.28 px on the inner lips
    assert error.mean() <= 0.25
    assert error[:, others].mean() <= 0.22
    assert error[:, inner].mean() <= 0.4  # the inner lip contour, where teeth and cavity appear
    rigid = [FEATURE_INDEX[name] for name in ("right_brow_inner", "left_brow_inner", "nose_bridge", "nose_tip")]
    assert error[-10:, rigid].mean() < 0.35
    assert np.polyfit(np.arange(40), error.mean(axis=1), 1)[0] < 0.01


def test_points_are_looked_for_again_where_their_support_moved_them():
    # every support group moved by one affine map since the keyframe: each member is predicted exactly
    rng = np.random.default_rng(7)
    keyframe_points = rng.uniform(100, 300, (48, 2))
    moved = keyframe_points @ np.array([[1.02, 0.03], [-0.04, 0.97]]).T + (5.0, -3.0)
    estimate = moved + rng.normal(0, 0.01, moved.shape)
    rows, starts = tracker._supported_starts(keyframe_points, estimate)
    assert set(INNER_LIP) <= set(rows.tolist())
    assert np.abs(starts - moved[rows]).max() < 0.1
    # an inner lip point whose own estimate slid 8 px away is still predicted where its lip is
    estimate[FEATURE_INDEX["lip_inner_lower_middle"]] += (0.0, -8.0)
    rows, starts = tracker._supported_starts(keyframe_points, estimate)
    row = list(rows).index(FEATURE_INDEX["lip_inner_lower_middle"])
    assert np.linalg.norm(starts[row] - moved[FEATURE_INDEX["lip_inner_lower_middle"]]) < 0.1


@pytest.mark.data
def test_automatic_points_on_a_grid_clip_fall_on_the_face_in_feature_order():
    from talkmesh.io.video import VideoReader

    frame = next(iter(VideoReader(real_data("video", "grid", "bbaf2n.mpg"))))[2]
    points = landmarks.initial_points_automatic(frame)
    name = FEATURE_INDEX
    assert points.shape == (48, 2)
    # the subject's right eye is on the image's left, eyes above the nose tip above the mouth above the chin
    assert points[name["right_eye_outer"], 0] < points[name["left_eye_outer"], 0]
    eyes_y = points[[name["right_eye_top"], name["left_eye_top"]], 1].max()
    assert eyes_y < points[name["nose_tip"], 1] < points[name["lip_outer_upper_middle"], 1] \
        < points[name["lip_outer_lower_middle"], 1] < points[name["chin"], 1]
    interocular = np.linalg.norm(points[name["right_eye_outer"]] - points[name["left_eye_outer"]])
    assert 40 < interocular < 120  # a GRID face at 360x288


def _mouth_layout():
    """48 points of a frontal face at 640x480 (the demo's first frame, rounded): eyes, brows, nose, lips."""
    points = np.zeros((48, 2))
    points[:8] = [(245, 230), (262, 222), (280, 230), (262, 236), (350, 230), (368, 222), (385, 230), (368, 236)]
    points[8:14] = [(240, 205), (262, 198), (285, 203), (345, 203), (368, 198), (390, 205)]
    points[14:18] = [(315, 235), (315, 290), (298, 292), (332, 292)]
    points[18:30] = [(258, 340), (270, 330), (290, 324), (312, 324), (334, 324), (354, 330), (366, 340),
                     (354, 352), (334, 359), (312, 361), (290, 359), (270, 352)]
    points[30:38] = [(262, 340), (285, 338), (312, 338), (340, 338), (362, 340), (340, 341), (312, 340), (285, 341)]
    points[38:48] = [(220, 300), (225, 350), (240, 390), (275, 420), (312, 430), (350, 420), (385, 390),
                     (400, 350), (405, 300), (312, 380)]
    return points


def _turned(points):
    """``points`` (48, 2) under a head turn of 3 degrees, a zoom of 2 % and a shift: (points (48, 2), linear (2, 2))."""
    angle = np.radians(3.0)
    linear = 1.02 * np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    return points @ linear.T + (6.0, -4.0), linear


def test_shape_prior_puts_a_sealed_lower_lip_back_and_follows_the_head():
    keyframe_points = _mouth_layout()
    # the head turns 3 degrees, zooms 2 % and shifts; the mouth opens by 9 px (the lower lip and jaw drop)
    opened = keyframe_points.copy()
    opened[[25, 26, 27, 28, 29, 35, 36, 37, 40, 41, 42, 43, 44, 47]] += (0.0, 9.0)
    moved, linear = _turned(opened)
    prior = tracker._ShapePrior(keyframe_points, moved, 0.025)
    refined = np.ones(48, bool)
    rows, places, limits = prior.inner(moved, refined, 2.0)
    assert sorted(rows.tolist()) == [31, 32, 33, 35, 36, 37]
    np.testing.assert_allclose(places, moved[rows], atol=1e-6)  # the true layout keeps every prior
    rows, places = prior.corners(moved, refined)
    np.testing.assert_allclose(places, moved[rows], atol=1e-6)
    # a corner its alignment did not confirm follows the rest of the outer lip: under the head's motion alone,
    # to where it is
    unconfirmed = refined.copy()
    unconfirmed[list(rows)] = False
    turned, _ = _turned(keyframe_points)
    rows, places = tracker._ShapePrior(keyframe_points, turned, 0.025).corners(turned, unconfirmed)
    np.testing.assert_allclose(places, turned[rows], atol=1e-6)
    assert np.isclose(prior.limit, 0.025 * 1.02 * 108)  # the mouth is 108 px wide at the keyframe
    np.testing.assert_allclose(limits, prior.limit)
    # the tracker showed the lips apart while they are sealed: the lower inner middle 12 px below its lip
    wrong = moved.copy()
    wrong[FEATURE_INDEX["lip_inner_lower_middle"]] += linear @ (0.0, 12.0)
    rows, places, _ = prior.inner(wrong, refined, 2.0)
    row = list(rows).index(FEATURE_INDEX["lip_inner_lower_middle"])
    assert np.linalg.norm(places[row] - moved[FEATURE_INDEX["lip_inner_lower_middle"]]) < 1e-6
    # an outer lip its alignment did not confirm allows twice the distance
    refined[[26, 27, 28]] = False
    _, _, limits = prior.inner(wrong, refined, 2.0)
    assert np.isclose(limits[row], 2 * prior.limit)


def test_shape_prior_keeps_a_studio_render_closer_to_the_truth(studio_take):
    frames, truth = studio_take
    with_prior = tracker.track_points(frames, truth[0])
    without = tracker.track_points(frames, truth[0], shape_tolerance=0)
    mouth = list(range(18, 38))
    error, plain = errors(with_prior, truth)[:, mouth], errors(without, truth)[:, mouth]
    print(f"mouth error with the shape prior {error.mean():.3f} px (max {error.max():.2f}), "
          f"without {plain.mean():.3f} px (max {plain.max():.2f})")
    # measured 0.221 px (max 3.40) against 0.261 px (max 6.68)
    assert error.mean() < plain.mean() and error.max() <= plain.max() + 0.25
    assert not (without.flags & point_sets.PRIOR).any()


def test_eyelids_follow_a_blink_in_a_studio_render(rig):
    frames, points = render_take(rig, seed=7, count=30)
    tops = [FEATURE_INDEX["right_eye_top"], FEATURE_INDEX["left_eye_top"]]
    opening = np.linalg.norm(points[:, tops] - points[:, [FEATURE_INDEX["right_eye_bottom"],
                                                          FEATURE_INDEX["left_eye_bottom"]]], axis=2)
    blink = np.arange(17, 25)  # this take's lids close in frames 18-20 and open by frame 23
    assert opening[19].max() < 0.3 * opening[0].min()
    error = errors(tracker.track_points(frames, points[0]), points)[blink][:, tops]
    full = errors(tracker.track_points(frames, points[0], lid_windows=False), points)[blink][:, tops]
    print(f"eye tops in the blink: {error.mean():.2f} px (max {error.max():.1f}), "
          f"full windows {full.mean():.2f} px (max {full.max():.1f})")
    # measured 1.10 px (max 2.4) against 3.02 px (max 8.6)
    assert error.mean() <= 1.6 and error.max() <= 4.0
    assert full.mean() > 2 * error.mean()


def _widened_and_opened():
    """The mouth layout under a head turn and zoom, widened 10 % and opened (the lower lip drops 9 px):
    (points (48, 2), the turn's linear part (2, 2), the shape prior from the layout as keyframe)."""
    keyframe_points = _mouth_layout()
    posed = keyframe_points.copy()
    posed[18:38, 0] = 312 + 1.1 * (posed[18:38, 0] - 312)
    posed[[25, 26, 27, 28, 29, 35, 36, 37]] += (0.0, 9.0)
    moved, linear = _turned(posed)
    return moved, linear, tracker._ShapePrior(keyframe_points, moved, 0.025)


def test_an_outer_lip_point_that_slid_along_the_lip_is_put_back_in_the_contour():
    moved, linear, prior = _widened_and_opened()
    rows, places = prior.along_outer_lip(moved)
    assert sorted(rows.tolist()) == [19, 20, 21, 22, 23, 25, 26, 27, 28, 29]
    np.testing.assert_allclose(places, moved[rows], atol=1e-6)  # the true layout keeps its places
    # the upper lip's middle slid 8 px along the lip (its prediction and its alignment both)
    middle = FEATURE_INDEX["lip_outer_upper_middle"]
    slid = moved.copy()
    slid[middle] += linear @ (8.0, 0.0)
    rows, places = prior.along_outer_lip(slid)
    row = list(rows).index(middle)
    np.testing.assert_allclose(places[row], moved[middle], atol=1e-6)
    others = np.arange(len(rows)) != row
    assert np.linalg.norm(places[others] - slid[rows[others]], axis=1).max() < prior.limit  # they stay put
    # moved across the lip (the lip opening) a point keeps its place: only the component along the lip counts
    lowered = moved.copy()
    lowered[middle] += linear @ (0.0, 3.0)
    _, places = prior.along_outer_lip(lowered)
    np.testing.assert_allclose(places[row], lowered[middle], atol=1e-6)


def test_an_outer_lip_point_lost_below_its_lip_is_put_back_across_it():
    moved, linear, prior = _widened_and_opened()
    rows, neighbours, places = prior.across_outer_lip(moved)
    assert sorted(rows.tolist()) == [19, 20, 21, 22, 23, 25, 26, 27, 28, 29]
    middle = list(rows).index(FEATURE_INDEX["lip_outer_lower_middle"])
    assert sorted(neighbours[middle].tolist()) == [FEATURE_INDEX["lip_outer_lower_4"], FEATURE_INDEX["lip_outer_lower_2"]]
    # the true layout keeps its places, but at the corners, which stay while the lower lip drops between them
    inside = ~np.isin(neighbours, point_sets.MOUTH_CORNERS).any(axis=1)
    np.testing.assert_allclose(places[inside], moved[rows[inside]], atol=1e-6)
    # a lower lip point 15 px below its lip (studio seed 4's 90 s corpus, for 2,000 frames) goes back to it
    point = FEATURE_INDEX["lip_outer_lower_4"]
    lost = moved.copy()
    lost[point] += linear @ (2.0, 15.0)
    rows, neighbours, places = prior.across_outer_lip(lost)
    row = list(rows).index(point)
    np.testing.assert_allclose(places[row], moved[point] + linear @ (2.0, 0.0), atol=1e-6)  # across only
    apart = ~np.isin(neighbours, [point]).any(axis=1) & inside & (rows != point)
    np.testing.assert_allclose(places[apart], lost[rows[apart]], atol=1e-6)  # the points it is no neighbour of


def test_an_inner_corner_left_behind_follows_its_outer_corner_not_the_other_way():
    keyframe_points = _mouth_layout()
    moved, linear = _turned(keyframe_points)
    corner, inner = FEATURE_INDEX["lip_outer_left_corner"], FEATURE_INDEX["lip_inner_left_corner"]
    # the inner corner's flow stayed 20 px behind the head (studio seed 5's third held-out render), unconfirmed;
    # its outer corner's alignment held
    stuck = moved.copy()
    stuck[inner] -= linear @ (20.0, 0.0)
    confirmed = np.ones(48, bool)
    confirmed[inner] = False
    prior = tracker._ShapePrior(keyframe_points, stuck, 0.025)
    rows, places = prior.corners(stuck, confirmed)
    row = list(rows).index(corner)
    # the confirmed corner is not dragged after its unconfirmed inner corner: the outer lip puts it where it is
    np.testing.assert_allclose(places[row], moved[corner], atol=1e-6)
    rows, places = prior.inner_corners(stuck)
    assert sorted(rows.tolist()) == sorted(inner for _, inner in point_sets.CORNER_PAIRS)
    np.testing.assert_allclose(places, moved[rows], atol=1e-6)  # both inner corners at their true places
    # both confirmed, the outer corner keeps following its inner corner
    confirmed[inner] = True
    _, places = prior.corners(stuck, confirmed)
    assert np.linalg.norm(places[row] - moved[corner]) > 19.0


def test_an_eyelid_that_slid_along_its_eye_is_put_back_and_a_blink_is_left_alone():
    keyframe_points = _mouth_layout()
    moved, linear = _turned(keyframe_points)
    top = FEATURE_INDEX["left_eye_top"]
    prior = tracker._ShapePrior(keyframe_points, moved, 0.025)
    rows, places = prior.along_eye(moved)
    assert sorted(rows.tolist()) == sorted(row for row, _ in point_sets.LID_CORNERS)
    np.testing.assert_allclose(places, moved[rows], atol=1e-6)
    slid = moved.copy()
    slid[top] += linear @ (-14.0, 0.0)
    _, places = prior.along_eye(slid)
    np.testing.assert_allclose(places[list(rows).index(top)], moved[top], atol=1e-6)
    blink = moved.copy()
    blink[top] += linear @ (0.0, 12.0)  # the lid closes: across the eye, no prior
    _, places = prior.along_eye(blink)
    np.testing.assert_allclose(places, blink[rows], atol=1e-6)


def test_a_point_lost_far_from_its_place_is_found_again_where_the_detector_puts_it(studio_take):
    frames, truth = studio_take
    settings = point_sets.TrackerSettings()
    stepper = tracker._Stepper(settings, (640, 480))
    gray = [cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY) for frame in frames]
    first, later = stepper.frame(gray[0]), stepper.frame(gray[30])
    template = (stepper.template(first, truth[0]), np.tile(np.eye(2), (48, 1, 1)))
    check = tracker._detector_check(gray[0], truth[0], settings)
    assert check is not None and np.isclose(check.limit, 0.15 * landmarks.interocular_px(truth[0]))
    # the track as it was: every point right but the left mouth corner, collapsed 40 px into the mouth
    corner = FEATURE_INDEX["lip_outer_left_corner"]
    estimate, flags = truth[30].copy(), np.full(48, point_sets.REFINED, np.uint8)
    estimate[corner] -= (40.0, 0.0)
    stepper.recover(30, gray[30], later, template, check, estimate, flags)
    error = np.linalg.norm(estimate - truth[30], axis=1)
    print(f"the corner {error[corner]:.2f} px from its true place after recovery")
    assert error[corner] < 2.0  # measured 0.40 px: aligned with the keyframe again from the detector's place
    assert flags[corner] & point_sets.RECOVERED
    others = np.arange(48) != corner
    assert not (flags[others] & point_sets.RECOVERED).any()  # the detector's error is well inside its tolerance
    np.testing.assert_array_equal(estimate[others], truth[30][others])


def test_an_inner_eye_corner_whose_alignment_failed_is_aligned_again_from_where_the_head_carries_it(studio_take):
    frames, truth = studio_take
    stepper = tracker._Stepper(point_sets.TrackerSettings(), (640, 480))
    gray = [cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY) for frame in frames]
    first, later = stepper.frame(gray[0]), stepper.frame(gray[30])
    keyframe = stepper.template(first, truth[0])
    # dragged 4 px along the eye (a blink's flow), its own alignment failed; the other points aligned
    corner = FEATURE_INDEX["right_eye_inner"]
    estimate, flags = truth[30].copy(), np.full(48, point_sets.REFINED, np.uint8)
    estimate[corner] += (4.0, 0.0)
    flags[corner] = point_sets.DENSE
    affine = np.tile(np.eye(2), (48, 1, 1))
    stepper.restart_eye_corners(later, keyframe, affine, estimate, flags)
    error = np.linalg.norm(estimate[corner] - truth[30][corner])
    print(f"the corner {error:.2f} px from its true place")
    assert error < 0.5 and flags[corner] & point_sets.REFINED
    others = np.arange(48) != corner
    np.testing.assert_array_equal(estimate[others], truth[30][others])
    # with fewer than three head points aligned in the frame, nothing carries it: the prediction stands
    estimate, flags = truth[30].copy(), np.full(48, point_sets.DENSE, np.uint8)
    estimate[corner] += (4.0, 0.0)
    flags[[FEATURE_INDEX["nose_bridge"], FEATURE_INDEX["nose_tip"]]] = point_sets.REFINED
    before = estimate.copy()
    stepper.restart_eye_corners(later, keyframe, np.tile(np.eye(2), (48, 1, 1)), estimate, flags)
    np.testing.assert_array_equal(estimate, before)
    assert not flags[corner] & point_sets.REFINED


def test_without_a_face_or_with_recovery_turned_off_the_detector_check_stands_aside(sequence, studio_take):
    frames, truth = sequence
    assert tracker._detector_check(cv2.cvtColor(frames[0], cv2.COLOR_BGR2GRAY), truth[0],
                                   point_sets.TrackerSettings()) is None
    face_frames, face_truth = studio_take
    off = point_sets.TrackerSettings(recovery_interval=0)
    assert tracker._detector_check(cv2.cvtColor(face_frames[0], cv2.COLOR_BGR2GRAY), face_truth[0], off) is None


def test_a_drive_video_whose_first_frames_show_no_face_is_tracked_from_the_first_face_and_held_before_it(
        tiny_run, tmp_path, caplog):
    from talkmesh.io.video import VideoReader, VideoWriter
    from talkmesh.tracking.clips import track_video

    source = tiny_run / "demo/heldout/heldout01/video.mp4"
    reader = VideoReader(source)
    faces = [frame for index, _, frame in reader if index < 8]
    grey = np.full_like(faces[0], 128)  # a damaged start: GRID s1's lrarzn opens on 12 such frames
    for name, frames in (("faces.mkv", faces), ("late.mkv", [grey] * 3 + faces)):
        with VideoWriter(tmp_path / name, fps=reader.fps, size=reader.size, lossless=True) as writer:
            for frame in frames:
                writer.write(frame)
    arguments = {"reference_video": tiny_run / "demo/corpus.mp4",
                 "reference_points_path": tiny_run / "demo/points.json"}
    track_video(tmp_path / "faces.mkv", tmp_path / "faces.npz", **arguments)
    with caplog.at_level("WARNING", logger="talkmesh"):
        track_video(tmp_path / "late.mkv", tmp_path / "late.npz", **arguments)
    assert "late.mkv: the landmark detector finds no face on its first 3 frames" in caplog.text
    with np.load(tmp_path / "faces.npz") as alone, np.load(tmp_path / "late.npz") as late:
        assert len(late["points"]) == 11
        for key in ("points", "stabilized_points", "homographies", "flags"):  # from the first face on: the same track
            np.testing.assert_allclose(late[key][3:], alone[key], err_msg=key)
        np.testing.assert_array_equal(late["points"][:3], np.repeat(alone["points"][:1], 3, axis=0))
        assert (late["flags"][:3] == point_sets.LOST).all()
