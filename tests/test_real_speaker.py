"""The real-speaker measures: signals at other frame rates, the meshes' lip gap, correlations, lags, tracking."""
import numpy as np
import pytest

from talkmesh.core.features import EYE_OUTER_CORNERS, INNER_LIP_LOWER_MIDDLE, INNER_LIP_UPPER_MIDDLE, MOUTH_CORNERS
from talkmesh.report import real_speaker
from talkmesh.report.mouth_metrics import mouth_width_px


def test_values_are_taken_at_other_times_by_linear_interpolation():
    values = np.array([0.0, 10.0, 20.0, 30.0])  # at 10 fps
    np.testing.assert_allclose(real_speaker.at_times(values, 10.0, [0.0, 0.05, 0.25, 1.0]), [0, 5, 25, 30])
    assert real_speaker.at_times(np.zeros((4, 3)), 10.0, [0.1, 0.2]).shape == (2, 3)


def lip_examples(vertex_count=60):
    """A neutral, a jaw-open example (lower inner lip 1 cm down) and a smile (no vertical lip motion)."""
    rng = np.random.default_rng(3)
    neutral = rng.normal(size=(vertex_count, 3))
    handles = np.arange(48)
    jaw, smile = neutral.copy(), neutral.copy()
    jaw[handles[INNER_LIP_LOWER_MIDDLE], 1] -= 1.0
    smile[:, 0] *= 1.2
    return np.stack([neutral, jaw, smile]), handles


def test_the_meshes_lip_gap_follows_the_opening_example():
    examples, handles = lip_examples()
    weights = np.array([[0, 0.0, 0], [0, 0.5, 0], [0, 1.0, 1.0]])
    gap = real_speaker.handles_inner_gap(real_speaker.blended_handles(weights, examples, handles, reference=0))
    rest = examples[0, handles[INNER_LIP_UPPER_MIDDLE], 1] - examples[0, handles[INNER_LIP_LOWER_MIDDLE], 1]
    np.testing.assert_allclose(gap - rest, [0.0, 0.5, 1.0])


def test_best_lag_finds_a_known_shift_and_correlation_ignores_missing_frames():
    rng = np.random.default_rng(0)
    signal = np.convolve(rng.normal(size=80), np.ones(5) / 5, mode="same")
    later = np.r_[np.zeros(2), signal[:-2]]
    assert real_speaker.best_lag(later, signal) == 2
    assert real_speaker.best_lag(signal, later) == -2
    holed = signal.copy()
    holed[10:15] = np.nan
    assert real_speaker.correlation(holed, signal) == pytest.approx(1.0)
    assert real_speaker.correlation(np.ones(10), signal[:10]) == 0.0


def video_points_with_gap(gap_px):
    """(T, 48, 2) points whose inner-lip middles are ``gap_px`` apart, eyes 60 px apart."""
    points = np.zeros((len(gap_px), 48, 2))
    points[:, INNER_LIP_LOWER_MIDDLE, 1] = gap_px
    points[:, EYE_OUTER_CORNERS[1], 0] = 60.0
    return points


def test_speech_that_opens_with_the_video_correlates_and_a_flat_baseline_does_not():
    examples, handles = lip_examples()
    speech_fps, video_fps = 30.0, 25.0
    t_speech = np.arange(90) / speech_fps
    opening = np.clip(np.sin(2 * np.pi * 1.3 * t_speech), 0, None)
    weights = np.zeros((90, 3))
    weights[:, 1] = opening
    phones = np.where(opening > 0.2, "AA", "M")
    t_video = np.arange(75) / video_fps
    video = video_points_with_gap(8 * np.clip(np.sin(2 * np.pi * 1.3 * t_video), 0, None))
    corpus = np.zeros((10, 3))  # a corpus that never opens: the mean-viseme baseline stays shut
    figures = real_speaker.speech_against_video(weights, speech_fps, phones, video, video_fps, examples, handles, 0,
                                                corpus, np.array(["AA"] * 5 + ["M"] * 5),
                                                drive_weights=real_speaker.at_times(weights, speech_fps, t_video))
    assert figures["speech_opening_correlation"] > 0.98 and figures["speech_opening_lag_frames"] == 0
    assert figures["mean_viseme_opening_correlation"] == 0.0
    assert figures["drive_opening_correlation"] > 0.98
    assert figures["speech_vs_drive_weight_correlation"] == pytest.approx(1.0)
    assert figures["frames"] == 75


def test_mesh_closures_count_where_his_lips_close_judged_by_the_corpus_animation_s_own_closed_lips():
    examples, handles = lip_examples()
    fps = 25.0
    phones = np.array((["AA"] * 6 + ["M"] * 3) * 4 + ["AA"] * 6)
    closing = np.zeros((len(phones), 3))
    closing[:, 1] = (phones == "AA").astype(float)  # the jaw opens on /AA/, shuts on /M/
    half_open = closing.copy()
    half_open[phones == "M", 1] = 0.7  # never below the corpus's closed-lip threshold
    video_gap = np.where(phones == "M", 0.5, 8.0)
    video_gap[-15:-6] = 8.0  # his lips do not meet at the last /M/: it does not count
    corpus = np.array([[0, 0.05, 0]] * 5 + [[0, 1.0, 0]] * 5)
    corpus_phones = np.array(["M"] * 5 + ["AA"] * 5)
    learnt = real_speaker.mesh_closure_threshold(corpus, corpus_phones, examples, handles, 0)
    rest = examples[0, handles[INNER_LIP_UPPER_MIDDLE], 1] - examples[0, handles[INNER_LIP_LOWER_MIDDLE], 1]
    assert learnt["closed_gap_px"] == pytest.approx(rest + 0.05) and learnt["open_gap_px"] == pytest.approx(rest + 1)
    for speech, closed in ((closing, 1.0), (half_open, 0.0)):
        figures = real_speaker.speech_against_video(speech, fps, phones, video_points_with_gap(video_gap), fps,
                                                    examples, handles, 0, corpus, corpus_phones, drive_weights=closing,
                                                    video_phones=phones, closure_threshold_px=2.0)
        assert figures["speech_closures"] == figures["drive_closures"] == 3
        assert figures["speech_closures_closed_fraction"] == closed and figures["drive_closures_closed_fraction"] == 1
        assert figures["mesh_closure_threshold"] == pytest.approx(learnt["threshold_px"])
    assert "speech_closures" not in real_speaker.speech_against_video(
        closing, fps, phones, video_points_with_gap(video_gap), fps, examples, handles, 0, corpus, corpus_phones)


def test_lips_that_spread_and_round_with_the_video_s_correlate_in_width_and_a_jaw_alone_does_not():
    examples, handles = lip_examples()
    fps = 25.0
    spread = np.clip(np.sin(2 * np.pi * 0.9 * np.arange(75) / fps), -0.5, None)  # below 0: rounder than at rest
    weights = np.zeros((75, 3))
    weights[:, 2] = spread
    width = mouth_width_px(real_speaker.blended_handles(weights, examples, handles, reference=0))
    corners = examples[0, handles[list(MOUTH_CORNERS)]]
    assert width[0] == pytest.approx(np.linalg.norm(corners[1, :2] - corners[0, :2]))
    video = video_points_with_gap(np.zeros(75))
    video[:, MOUTH_CORNERS[0], 0] = -(25 + 4 * spread)
    video[:, MOUTH_CORNERS[1], 0] = 25 + 4 * spread
    jaw = np.zeros((75, 3))
    jaw[:, 1] = np.abs(spread)
    figures = real_speaker.speech_against_video(weights, fps, np.array(["IY"] * 75), video, fps, examples, handles, 0,
                                                np.zeros((4, 3)), np.array(["IY"] * 4), drive_weights=jaw)
    assert figures["speech_width_correlation"] > 0.99
    assert figures["drive_width_correlation"] == 0.0  # the jaw example does not move the corners
    assert figures["mean_viseme_width_correlation"] == 0.0


def test_tracking_is_measured_against_the_detector_in_interocular_percent_without_faceless_frames():
    detected = video_points_with_gap(np.zeros(4))
    tracked = detected.copy()
    tracked[:, :, 0] += 3.0  # 3 px = 5 % of the 60 px between the outer eye corners
    detected[2] = np.nan
    figures = real_speaker.tracking_against_landmarks(tracked, detected)
    assert figures["track_landmark_distance_px"] == pytest.approx(3.0)
    assert figures["track_landmark_distance_percent_iod"] == pytest.approx(5.0)
    assert figures["track_landmark_frames"] == 3


def test_summary_weights_by_frames_and_keeps_the_worst_sentence():
    summary = real_speaker.summarize({"a": {"frames": 30, "speech_opening_correlation": 0.9, "x_lag_frames": -1},
                                      "b": {"frames": 10, "speech_opening_correlation": 0.5, "x_lag_frames": 2}})
    assert summary["speech_opening_correlation"] == pytest.approx(0.8)
    assert summary["speech_opening_correlation_worst"] == 0.5
    assert summary["x_lag_frames_max_abs"] == 2 and summary["frames"] == 40 and summary["sentences"] == 2


def test_a_test_sentence_is_measured_from_the_workflow_s_files_against_its_video(tiny_run, tmp_path):
    """The demo's held-out sentence stands in for a real one: it is an utterance and a drive video of one name."""
    import json

    from talkmesh.stages.real_speaker import metrics_real_closure_thresholds, metrics_real_sentence, metrics_real_speaker

    run, name = tiny_run, "heldout01"
    thresholds = metrics_real_closure_thresholds(run / "corpus/stabilized.mkv", run / "corpus/frame_phones.tsv",
                                                 run / "corpus/head_motion.npz", tmp_path / "thresholds.json")
    # the detector on the corpus's own frames: its /p b m/ closed, its open vowels open
    assert thresholds["closed_frames"] >= 5 and thresholds["open_frames"] >= 5  # a 10 s corpus: 9 closed
    assert thresholds["closed_gap_px"] < thresholds["closure_threshold_px"] < thresholds["open_gap_px"]
    paths = {"video": run / f"demo/heldout/{name}/video.mp4", "speech_weights": run / f"speech/{name}/weights.npz",
             "speech_labels": run / f"speech/{name}/frame_phones.tsv", "drive_weights": run / f"drive/{name}/weights.npz",
             "drive_track": run / f"drive/{name}/track.npz", "examples": run / "meshik/examples.npz",
             "corpus_weights": run / "corpus/weights.npz", "corpus_labels": run / "corpus/frame_phones.tsv",
             "morphable": run / "mmm/morphable.npz", "mouth": run / f"speech/{name}/mouth.mkv",
             "stabilized": run / "corpus/stabilized.mkv",
             "baseline_mouth": run / f"speech/{name}/mouth_viseme_lookup.mkv",
             "closure_thresholds": tmp_path / "thresholds.json",
             "motion": run / "corpus/head_motion.npz", "info": run / "corpus/info.json",
             "points": run / "demo/points.json"}
    out = tmp_path / name / "real_metrics.json"
    out.parent.mkdir()
    figures = metrics_real_sentence(paths, 30000 / 1001, out)
    assert json.loads(out.read_text()) == figures
    # the drive path follows the video it was solved from, the speech path the same sentence's audio
    assert figures["drive_opening_correlation"] > 0.8
    assert figures["speech_opening_correlation"] > 0.5
    assert abs(figures["speech_opening_lag_frames"]) <= 3
    # two independent estimates of the same points (the detector on the synthetic face at 320x240: 5.6%)
    assert figures["track_landmark_distance_percent_iod"] < 8
    assert figures["synthesized_mouth_psnr_db"] > 20 and figures["synthesized_lip_landmark_error_percent"] < 10
    assert figures["viseme_lookup_mouth_psnr_db"] < figures["synthesized_mouth_psnr_db"]  # the baseline, beside it
    summary = metrics_real_speaker([out], tmp_path / "thresholds.json", tmp_path / "real_speaker.json")
    assert summary["sentences"] == 1 and summary["per_sentence"][name] == figures
    assert summary["detector_closure_threshold_px"] == thresholds["closure_threshold_px"]


def test_a_real_video_is_brought_into_the_corpus_frame_as_another_take(tmp_path):
    """A video of the corpus's first frame moved 6 px right and 4 px down: its mouth crops are the corpus's crop
    and its points come back to where they are in the corpus (no face for the cascade: the take's similarity is
    fitted to flow, as the stabilize stage does then)."""
    import cv2

    from talkmesh.io.video import VideoWriter

    rng = np.random.default_rng(3)
    template = cv2.GaussianBlur(rng.integers(0, 255, (120, 160, 3), np.uint8), (0, 0), 2.0)
    template = cv2.normalize(template, None, 0, 255, cv2.NORM_MINMAX)
    shift = np.float32([[1, 0, 6], [0, 1, 4]])
    video = tmp_path / "moved.mkv"
    with VideoWriter(video, fps=25, size=(160, 120), lossless=True) as writer:
        for _ in range(3):
            writer.write(cv2.warpAffine(template, shift, (160, 120), borderMode=cv2.BORDER_REFLECT))
    mask = np.zeros((120, 160), bool)
    mask[20:100, 30:130] = True
    box = (50, 70, 110, 100)
    corpus_points = np.column_stack([np.linspace(55, 105, 48), np.linspace(72, 98, 48)])
    crops, points = real_speaker.real_video_in_crop(video, template, mask, box, np.stack([corpus_points + [6, 4]] * 3))
    expected = template[70:100, 50:110].astype(np.float32) / 255
    assert crops.shape == (3, 30, 60, 3)
    assert np.abs(crops - expected).mean() < 0.01
    np.testing.assert_allclose(points, np.stack([corpus_points - [50, 70]] * 3), atol=0.1)


def test_the_alignment_s_summary_is_weighted_by_word_boundaries_over_the_sentences_that_have_a_timing():
    summary = real_speaker.summarize({
        "a": {"frames": 30, "alignment_word_boundaries_within_40ms": 1.0, "alignment_word_boundaries": 12,
              "alignment_word_boundary_error_max_ms": 30.0},
        "b": {"frames": 90, "alignment_word_boundaries_within_40ms": 0.5, "alignment_word_boundaries": 4,
              "alignment_word_boundary_error_max_ms": 110.0},
        "c": {"frames": 10}})
    assert summary["alignment_word_boundaries"] == 16 and summary["frames"] == 130
    assert summary["alignment_word_boundaries_within_40ms"] == pytest.approx(14 / 16)
    assert summary["alignment_word_boundaries_within_40ms_worst"] == 0.5
    assert summary["alignment_word_boundary_error_max_ms"] == 110.0  # the largest, not a mean of the largest


def test_closures_are_counted_over_the_sentences_and_one_without_any_does_not_count_as_closed():
    summary = real_speaker.summarize({
        "a": {"frames": 75, "synthesized_closures_closed_fraction": 2 / 3, "synthesized_closures": 3},
        "b": {"frames": 75, "synthesized_closures_closed_fraction": 0.5, "synthesized_closures": 2},
        "c": {"frames": 75, "synthesized_closures_closed_fraction": 1.0, "synthesized_closures": 0}})
    assert summary["synthesized_closures"] == 5
    assert summary["synthesized_closures_closed_fraction"] == pytest.approx(3 / 5)
    none = real_speaker.summarize({"c": {"frames": 75, "synthesized_closures_closed_fraction": 1.0,
                                         "synthesized_closures": 0}})
    assert none["synthesized_closures"] == 0 and "synthesized_closures_closed_fraction" not in none


def test_a_corpus_the_detector_finds_no_face_in_cannot_give_a_closed_lip_threshold(tmp_path):
    """Frames without a face (a grey picture) under /p b m/ and open vowels: refused, naming the video."""
    from talkmesh.core.errors import InputError
    from talkmesh.io.video import VideoWriter

    video, labels = tmp_path / "stabilized.mkv", tmp_path / "frame_phones.tsv"
    with VideoWriter(video, fps=25, size=(160, 120), lossless=True) as writer:
        for _ in range(12):
            writer.write(np.full((120, 160, 3), 128, np.uint8))
    phones = ["SIL"] * 2 + ["B"] * 4 + ["AA"] * 4 + ["SIL"] * 2
    labels.write_text("frame\ttime_s\tphone\n" + "".join(f"{i}\t{i / 25:.2f}\t{p}\n" for i, p in enumerate(phones)))
    with pytest.raises(InputError, match="stabilized.mkv.*landmark detector.*no /p b m/ or no open-vowel"):
        real_speaker.detected_closure_thresholds(video, labels, (40, 60, 120, 100))


def test_the_synthesized_mouth_is_judged_by_the_detector_s_points_on_it_not_by_its_flow():
    """Given points that close where the real lips close, the closure counts and the landmark distance is zero."""
    from types import SimpleNamespace

    from talkmesh.report.mouth_metrics import inner_gap_px

    rng = np.random.default_rng(5)
    frames = 20
    real = np.tile(rng.uniform(10, 50, (48, 2)), (frames, 1, 1))
    real[:, INNER_LIP_LOWER_MIDDLE, 1] = real[:, INNER_LIP_UPPER_MIDDLE, 1] + np.r_[np.full(8, 6.0), [1.0] * 4,
                                                                                  np.full(8, 7.0)]
    phones = ["AA"] * 8 + ["M"] * 4 + ["AA"] * 8
    crops = np.full((frames, 30, 60, 3), 0.5, np.float32)
    model = SimpleNamespace(mask=np.ones((30, 60), bool))
    figures = real_speaker.mouth_against_video(model, (crops * 255).astype(np.uint8), real.copy(), 25.0, crops,
                                               real, 25.0, real[0], phones,
                                               {"closure_threshold_px": 2.0, "true_closure_threshold_px": 2.0})
    assert figures["closures"] == 1 and figures["closures_closed_fraction"] == 1.0
    assert figures["lip_landmark_error_percent"] == pytest.approx(0.0, abs=1e-9)
    assert figures["mouth_opening_correlation"] == pytest.approx(1.0) and figures["lag_frames"] == 0
    assert np.all(inner_gap_px(real)[8:12] == 1.0)
