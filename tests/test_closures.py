"""Closed lips held at /p b m/: the target learnt from a corpus's tracked lips, and where an utterance takes it."""
import numpy as np
import pytest
from helpers.phone_corpus import smoothed_phone_corpus

from talkmesh.core.settings import TrajectorySettings
from talkmesh.mmm import closures, phone_window, synthesis

FPS = 25.0


def made_corpus(sentences=6):
    """Sentences ``SIL AA AA AA B B AA AA SIL``: parameters (T, 2) whose first dimension is the lip gap, closed (0)
    on the frame before each /B/ segment and half open within it, as a closure the aligner hears late looks."""
    one = ["SIL"] * 4 + ["AA"] * 3 + ["B"] * 2 + ["AA"] * 2 + ["SIL"] * 12
    gap_one = [1.0] * 4 + [3.0, 3.0, 0.0, 1.5, 1.5, 3.0, 3.0] + [1.0] * 12
    labels = np.array(one * sentences)
    gap = np.array(gap_one * sentences, np.float64)
    parameters = np.stack([gap, np.arange(len(gap), dtype=np.float64) % 7], axis=1)
    return labels, parameters, gap


def test_the_target_is_the_mean_of_each_segments_most_closed_frame_and_says_where_it_lies():
    labels, parameters, gap = made_corpus()
    spans = [(start, start + 23) for start in range(0, len(labels), 23)]
    target, offsets = closures.closed_lips(parameters, labels, spans, gap)
    assert target[0] == 0.0  # the closed frame, not the segment's half-open mean
    np.testing.assert_allclose(target[1], parameters[gap == 0.0, 1].mean())
    assert offsets.tolist() == [-1] * len(spans)  # the lips met a frame before the /B/ the aligner heard
    # no /p b m/ in the training sentences: no target
    quiet = np.where(labels == "B", "AA", labels)
    assert closures.closed_lips(parameters, quiet, spans, gap)[0] is None
    with pytest.raises(ValueError, match="inner-lip gaps"):
        closures.closed_lips(parameters, labels, spans, gap[:-1])


@pytest.mark.parametrize("fps", [25.0, 30000 / 1001])
def test_an_utterance_holds_the_target_from_a_corpus_frame_before_each_closure_to_its_start(fps):
    labels = ["SIL"] * 3 + ["P"] * 3 + ["AA"] * 4 + ["M"] * 2 + ["SIL"] * 3
    weights = closures.hold_weights(labels, fps, (-1 / 25.0, 0.0))
    assert weights.tolist() == [0, 0.5, 1, 1, 0.5, 0, 0, 0, 0.5, 1, 1, 0.5, 0, 0, 0]
    parameters = np.ones((len(labels), 2))
    held = closures.hold_closures(parameters, labels, fps, np.zeros(2), (-1 / 25.0, 0.0))
    np.testing.assert_allclose(held[:, 0], 1 - weights)
    assert closures.hold_weights(["SIL", "AA", "SIL"], fps, (-0.04, 0.0)).sum() == 0  # nothing to close
    # lips that meet on the segment's first frame or the next (the studio's) are held there
    later = closures.hold_weights(labels, fps, (0.0, 1 / 25.0))
    assert later.tolist() == [0, 0, 0.5, 1, 1, 0.5, 0, 0, 0, 0.5, 1, 1, 0.5, 0, 0]


def test_where_the_lips_are_held_is_the_middle_half_of_where_the_corpus_s_lips_met():
    assert closures.closure_span_s([-1, -1, 0, 0, -1, 0, 1, 2], 25.0) == (-0.04, 0.0)  # GRID s1's: a frame early
    assert closures.closure_span_s([0, 0, 1, 1, 0, 1, 2, -1], 30.0) == (0.0, 1 / 30.0)
    assert closures.file_span_s({"closure_span_s": np.array([0.0, 0.04])}) == (0.0, 0.04)
    assert closures.file_span_s({"closure_lead_s": np.float64(0.04)}) == (-0.04, 0.0)  # a file from before


def test_a_phone_window_file_holds_the_target_and_the_phoneme_file_never_uses_it():
    targets = {"SIL": [0.0, 0.0], "B": [-1.0, 0.2], "AA": [2.0, 0.0], "IY": [0.8, 1.0]}
    labels, parameters = smoothed_phone_corpus(targets, 0, 30, noise=0.02, lead=1)
    gap = parameters[:, 0] + 1.0
    settings = TrajectorySettings(model="phone_window", iterations=5)
    arrays, figures = synthesis.train_speech_model(parameters, labels, settings, fps=FPS, gap=gap)
    assert arrays["closure_target"].shape == (2,)
    low, high = arrays["closure_span_s"] * FPS  # whole corpus frames around the segment's first, in order
    assert low == round(low) and high == round(high) and -1 <= low <= high <= 3
    assert figures["closure_segments"] > 20
    # the target is more closed than the mean of the /B/ frames, which the smoothing half opens
    assert arrays["closure_target"][0] < parameters[labels == "B", 0].mean() - 0.1
    without, _ = synthesis.train_speech_model(parameters, labels, settings, fps=FPS)
    assert "closure_target" not in without
    not_held, _ = synthesis.train_speech_model(parameters, labels, TrajectorySettings(
        model="phone_window", iterations=5, hold_closed_lips=False), fps=FPS, gap=gap)
    assert "closure_target" not in not_held and not_held["model"] == "phone_window"
    assert figures["test_error_held_closures"] > 0
    phonemes, _ = synthesis.train_speech_model(parameters, labels, TrajectorySettings(model="phonemes", iterations=5),
                                               fps=FPS, gap=gap)
    assert "closure_target" not in phonemes  # the trajectories close by their closure_weight


def test_articulation_moves_every_frame_further_from_the_trajectory_mean_and_1_leaves_it():
    trajectory = np.array([[0.0, 2.0], [1.0, 2.0], [5.0, 8.0]])
    mean = trajectory.mean(axis=0)
    wider = synthesis.articulated(trajectory, 1.5)
    np.testing.assert_allclose(wider.mean(axis=0), mean)
    np.testing.assert_allclose(wider - mean, 1.5 * (trajectory - mean))
    np.testing.assert_array_equal(synthesis.articulated(trajectory, 1.0), trajectory)


def test_a_speech_model_file_with_the_target_holds_it_in_every_prediction_and_one_without_is_left_as_it_is():
    targets = {"SIL": [0.0, 0.0], "B": [-1.0, 0.2], "AA": [2.0, 0.0], "IY": [0.8, 1.0]}
    labels, parameters = smoothed_phone_corpus(targets, 0, 30, noise=0.02, lead=1)
    settings = TrajectorySettings(model="phone_window", iterations=5)
    arrays, _ = synthesis.train_speech_model(parameters, labels, settings, fps=FPS, gap=parameters[:, 0] + 1.0)
    plain = phone_window.read_speech_model(arrays, "model.npz")
    held = closures.with_held_closures(plain, arrays)
    assert isinstance(held, closures.HoldingClosures) and held.dimensions == plain.dimensions == 2
    utterance = np.array(["SIL"] * 4 + ["AA"] * 5 + ["B"] * 3 + ["IY"] * 5 + ["SIL"] * 4)
    weights = closures.hold_weights(utterance, FPS, held.span_s)
    np.testing.assert_allclose(held.predict(utterance), plain.predict(utterance)
                               + weights[:, None] * (arrays["closure_target"] - plain.predict(utterance)))
    assert held.predict(utterance)[weights == 1, 0].max() < plain.predict(utterance)[weights == 1, 0].min()
    without = {key: value for key, value in arrays.items() if not key.startswith("closure_")}
    assert closures.with_held_closures(plain, without) is plain
