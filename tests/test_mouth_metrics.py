"""Measures of synthesized mouths against the truth, on made-up flows, gaps and phone sequences."""
import types

import numpy as np
import pytest

from talkmesh.core.errors import InputError
from talkmesh.core.features import INNER_LIP_UPPER_MIDDLE
from talkmesh.mmm import synthesis
from talkmesh.mmm.closures import bilabial_segments
from talkmesh.report import mouth_metrics

WIDTH, HEIGHT = 80, 50


def closed_mouth_points():
    """(48, 2) points of a closed mouth in an 80x50 crop: the inner contours half a pixel apart."""
    points = np.full((48, 2), 5.0)
    x = np.linspace(15, 65, 7)
    points[18:25] = np.c_[x, 25 - 6 * np.sin(np.linspace(0, np.pi, 7))]  # corner, upper outer, corner
    points[25:30] = np.c_[x[5:0:-1], 25 + 8 * np.sin(np.linspace(0, np.pi, 7))[5:0:-1]]  # lower outer
    inner = np.linspace(20, 60, 5)
    points[30:35] = np.c_[inner, np.full(5, 24.75)]  # corner, upper inner, corner
    points[34] = [60, 25.0]
    points[30] = [20, 25.0]
    points[35:38] = np.c_[inner[3:0:-1], np.full(3, 25.25)]  # lower inner, right to left
    return points


def opening_model():
    """A stand-in MMM with one shape coordinate: alpha px of downward motion below the mouth line."""
    y, _ = np.mgrid[0:HEIGHT, 0:WIDTH]
    basis = np.zeros((HEIGHT, WIDTH, 2))
    basis[..., 1] = (y > 25).astype(float)
    return types.SimpleNamespace(size=(WIDTH, HEIGHT), shape_mean=np.zeros(HEIGHT * WIDTH * 2, np.float32),
                                 shape_basis=basis.reshape(-1, 1).astype(np.float32))


def test_carried_inner_lips_part_with_their_own_lip():
    reference = closed_mouth_points()
    points = mouth_metrics.carried_lip_points(opening_model(), np.array([[0.0], [3.0], [6.0]]), reference)
    gap = mouth_metrics.inner_gap_px(points)
    # the lower inner lip, sampled inside the lower lip, moves with it; the upper one stays
    np.testing.assert_allclose(gap, [0.5, 3.5, 6.5], atol=1e-4)
    np.testing.assert_allclose(points[:, INNER_LIP_UPPER_MIDDLE], np.repeat(reference[None, INNER_LIP_UPPER_MIDDLE],
                                                                            3, 0), atol=1e-4)
    assert np.allclose(points[:, 0], reference[0])  # not a lip point: left alone
    assert mouth_metrics.mouth_width_px(reference) == pytest.approx(50.0)


def test_lag_is_found_in_either_direction():
    rng = np.random.default_rng(0)
    truth = np.convolve(rng.normal(size=120), np.ones(4) / 4, "same")
    for shift in (-3, 0, 2):
        late = np.roll(truth, shift)
        assert mouth_metrics.lag_frames(late, truth) == shift


def test_closures_count_only_where_the_truth_closes():
    phones = ["SIL", "AA", "M", "M", "AA", "AA", "B", "IY", "IY", "P", "P", "AA", "AA", "AA"]
    true_gap = np.array([1, 8, 0.2, 0.3, 8, 8, 0.1, 6, 6, 4, 4, 8, 8, 8], float)  # the P never closes in truth
    gap = np.array([1, 7, 2.5, 1.0, 7, 7, 3.0, 6, 6, 1, 1, 7, 7, 7], float)
    closed, closures = mouth_metrics.closures_closed(gap, true_gap, phones, threshold_px=1.5)
    assert (closed, closures) == (1, 2)  # M reaches 1.0; B stays at 3.0 (neighbours 7 and 6)
    assert bilabial_segments(phones) == [(2, 4), (6, 7), (9, 11)]


def test_summary_weights_frames_and_closures():
    each = [{"frames": 100, "closures": 1, "a_mouth_psnr_db": 20.0, "a_closures_closed_fraction": 0.0,
             "a_lag_frames": 1},
            {"frames": 300, "closures": 3, "a_mouth_psnr_db": 30.0, "a_closures_closed_fraction": 1.0,
             "a_lag_frames": -2}]
    summary = mouth_metrics.summarize(each)
    assert summary["a_mouth_psnr_db"] == pytest.approx(27.5)
    assert summary["a_closures_closed_fraction"] == pytest.approx(0.75)
    assert summary["a_lag_frames_max_abs"] == 2 and summary["frames"] == 400 and summary["closures"] == 4


def test_an_utterance_of_zero_length_stops_synthesis_with_the_file_named(tmp_path):
    labels = tmp_path / "frame_phones.tsv"
    labels.write_text("frame\ttime_s\tphone\n")
    out = tmp_path / "mouth.mkv"
    with pytest.raises(InputError, match=r"frame_phones.tsv: has zero length.*at least one video frame"):
        synthesis.synthesize_mouth(tmp_path / "morphable.npz", tmp_path / "model.npz", labels, 29.97, out,
                                parameters_path=tmp_path / "parameters.npz")
    assert not out.exists() and not (tmp_path / "parameters.npz").exists()


def speaker(opening):
    """A corpus of one made-up speaker: frame phones, MMM parameters (the opening model's alpha and one texture
    coordinate) and true points whose inner lips part by ``opening`` times the analysed amount."""
    phones = ["SIL"] * 3 + ["AA"] * 3 + ["M"] * 3 + ["AE"] * 3 + ["B"] * 3 + ["IY"] * 3
    alpha = np.array([0, 0, 0, 5, 6, 5, 1, 0, 1, 7, 8, 7, 1, 0, 1, 2, 2, 2], float) * opening
    reference = closed_mouth_points()
    true_points = np.repeat(reference[None], len(phones), 0)
    true_points[:, 35:38, 1] += 2 * alpha[:, None]
    return phones, np.c_[alpha, np.zeros(len(alpha))], reference, true_points


def test_closure_thresholds_follow_each_corpus_own_closed_and_open_lips():
    model = opening_model()
    model.split = lambda parameters: (parameters[..., :1], parameters[..., 1:])
    for opening in (1.0, 2.0):
        phones, parameters, reference, true_points = speaker(opening)
        learnt = mouth_metrics.corpus_closure_thresholds(model, parameters, phones, reference, true_points)
        # core frames: M and B at alpha 0 (carried gap 0.5, the reference's), AA and AE at 6 and 8 times opening
        assert learnt["closed_gap_px"] == pytest.approx(0.5, abs=1e-4)
        assert learnt["open_gap_px"] == pytest.approx(0.5 + 7 * opening, abs=1e-4)
        fraction = mouth_metrics.CLOSED_OPENING_FRACTION
        assert learnt["closure_threshold_px"] == pytest.approx(0.5 + fraction * 7 * opening, abs=1e-4)
        assert learnt["true_closed_gap_px"] == pytest.approx(0.5)
        assert learnt["true_closure_threshold_px"] == pytest.approx(0.5 + fraction * 14 * opening)


def test_a_corpus_without_open_vowels_cannot_learn_a_closure_threshold():
    with pytest.raises(InputError, match="no open-vowel"):
        mouth_metrics.closure_threshold(np.array([0.5, 0.6]), np.array([]), "corpus")
    with pytest.raises(InputError, match="no wider"):
        mouth_metrics.closure_threshold(np.array([3.0]), np.array([2.0]), "corpus")


def test_true_and_synthesized_gaps_can_have_thresholds_of_their_own():
    phones = ["AA", "M", "M", "AA", "B", "AA"]
    true_gap = np.array([8, 0.2, 0.3, 8, 1.2, 8], float)
    gap = np.array([7, 1.5, 1.8, 7, 1.6, 7], float)
    assert mouth_metrics.closures_closed(gap, true_gap, phones, threshold_px=1.7, true_threshold_px=1.0) == (1, 1)
    assert mouth_metrics.closures_closed(gap, true_gap, phones, threshold_px=1.7, true_threshold_px=1.5) == (2, 2)
