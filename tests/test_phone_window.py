"""The phone-window speech model: ridge regression from the phones around each frame to its parameters."""
import dataclasses

import numpy as np
import pytest
from helpers.phone_corpus import smoothed_phone_corpus

from talkmesh.core.errors import InputError
from talkmesh.core.settings import TrajectorySettings
from talkmesh.mmm import phones, synthesis
from talkmesh.mmm.phone_window import fit_phone_window, read_speech_model, window_offsets

FPS = 25.0
TARGETS = {"SIL": [0.0, 0.0], "M": [-1.0, 0.2], "AA": [2.0, 0.0], "IY": [0.8, 1.0], "UW": [0.3, -1.0]}


def corpus(seed=0, sentences=40, lead=3):
    """Frame phones and two parameters in which the mouth moves ``lead`` frames before the phone (anticipation,
    which no per-phone target shows), smoothed over 3 frames, plus noise; sentences apart by 12 silent frames."""
    return smoothed_phone_corpus(TARGETS, seed, sentences, noise=0.02, lead=lead)


def test_it_learns_anticipation_the_phoneme_trajectories_miss_and_keeps_them_in_the_file(tmp_path):
    labels, parameters = corpus()
    settings = TrajectorySettings(model="phone_window", iterations=20)
    arrays, figures = synthesis.train_speech_model(parameters, labels, settings, fps=FPS)
    # the phoneme trajectories cannot move before a phone starts; the window sees the phone 3 frames ahead
    assert figures["trajectory_test_nrmse_phone_window"] < 0.5 * figures["trajectory_test_nrmse_trained"], figures
    assert figures["trajectory_test_nrmse_phone_window"] < 0.1  # measured 0.028 (phoneme trajectories 0.74)
    np.savez(tmp_path / "model.npz", **arrays)
    with np.load(tmp_path / "model.npz") as stored:
        model = read_speech_model(stored, tmp_path / "model.npz")
    _, sets = phones.corpus_split(labels)
    a, b = sets["test"][0]
    assert np.abs(model.predict(labels[a:b]) - parameters[a:b]).max() < 0.15
    # the phoneme models stay in the file, for the viseme-lookup baseline and as the other model
    assert "phoneme_means" in arrays and str(arrays["model"]) == "phone_window"
    # auto measures both on the corpus's test sentences and keeps the phone window here
    chosen, auto = synthesis.train_speech_model(parameters, labels, dataclasses.replace(settings, model="auto"), fps=FPS)
    assert str(chosen["model"]) == "phone_window" and auto["phone_window_chosen"] == 1.0
    assert auto["test_error_phone_window"] < auto["test_error_phonemes"]


def test_another_frame_rate_reads_the_same_window_in_seconds():
    labels, parameters = corpus()
    _, sets = phones.corpus_split(labels)
    model, _ = fit_phone_window(parameters, labels, sets["train"], FPS, 0.36, ridges=(3.0,))
    assert len(model.offsets_s) == 19 and np.isclose(model.offsets_s[-1], 0.36)  # 9 frames either side at 25 fps
    utterance = ["SIL"] * 10 + ["AA"] * 8 + ["M"] * 4 + ["UW"] * 8 + ["SIL"] * 10
    doubled = [label for label in utterance for _ in range(2)]  # the same speech at 50 fps
    slow, fast = model.predict(utterance, FPS), model.predict(doubled, 2 * FPS)
    np.testing.assert_allclose(fast[::2], slow, atol=0.05)


def test_a_phone_never_seen_takes_a_seen_one_of_its_class():
    labels, parameters = corpus()
    _, sets = phones.corpus_split(labels)
    model, _ = fit_phone_window(parameters, labels, sets["train"], FPS, 0.2, ridges=(3.0,))
    # /B/ was never seen: it is a bilabial like /M/, and is synthesized as /M/ is
    with_b = model.predict(["SIL"] * 8 + ["B"] * 6 + ["SIL"] * 8)
    with_m = model.predict(["SIL"] * 8 + ["M"] * 6 + ["SIL"] * 8)
    np.testing.assert_array_equal(with_b, with_m)


def test_the_ridge_is_chosen_on_the_tuning_sentences_without_their_offsets():
    labels, parameters = corpus()
    _, sets = phones.corpus_split(labels)
    shifted = parameters.copy()
    for a, b in sets["tune"]:  # every tuning sentence at another rest pose: nothing the phones could predict
        shifted[a:b] += np.random.default_rng(a).normal(scale=3.0, size=2)
    _, clean = fit_phone_window(parameters, labels, sets["train"], FPS, 0.36, tune_spans=sets["tune"])
    _, offset = fit_phone_window(shifted, labels, sets["train"], FPS, 0.36, tune_spans=sets["tune"])
    assert clean["ridge"] == offset["ridge"] <= 10
    np.testing.assert_allclose(list(clean["tune_nrmse_by_ridge"].values()),
                               list(offset["tune_nrmse_by_ridge"].values()), rtol=1e-6)


def test_a_model_file_of_unknown_kind_or_without_its_arrays_is_refused(tmp_path):
    labels, parameters = corpus(sentences=10)
    arrays, _ = synthesis.train_speech_model(parameters, labels, TrajectorySettings(iterations=0, model="phonemes"),
                                             fps=FPS)
    assert str(arrays["model"]) == "phonemes"
    with pytest.raises(InputError, match=r"model\.npz.*unknown kind 'lstm'.*train the speech model again"):
        read_speech_model(arrays | {"model": np.array("lstm")}, tmp_path / "model.npz")
    with pytest.raises(InputError, match=r"model\.npz.*no phone-window model"):
        read_speech_model(arrays | {"model": np.array("phone_window")}, tmp_path / "model.npz")
    with pytest.raises(InputError, match=r"no frame rate"):
        synthesis.train_speech_model(parameters, labels, dataclasses.replace(TrajectorySettings(iterations=0),
                                                                              model="phone_window"))


def test_window_offsets_are_symmetric_frame_times():
    np.testing.assert_allclose(window_offsets(0.1, 30.0), np.array([-3, -2, -1, 0, 1, 2, 3]) / 30.0)


def test_the_takes_of_a_corpus_of_many_are_brought_to_one_mean_and_one_take_is_left_alone():
    from talkmesh.mmm.synthesis import without_take_means

    rng = np.random.default_rng(0)
    speech = rng.normal(size=(30, 4))
    light = np.repeat([[0.0, 0, 0, 0], [5.0, -2, 0, 1], [-3.0, 0, 4, 0]], 10, axis=0)  # each take's own offset
    moved = without_take_means(speech + light, clip_starts=[0, 10, 20])
    for start in (0, 10, 20):
        np.testing.assert_allclose(moved[start:start + 10].mean(0), (speech + light).mean(0), atol=1e-12)
    # within a take nothing changes
    np.testing.assert_allclose(np.diff(moved[10:20], axis=0), np.diff(speech[10:20], axis=0), atol=1e-12)
    np.testing.assert_array_equal(without_take_means(speech, clip_starts=[0]), speech)
    np.testing.assert_array_equal(without_take_means(speech), speech)
