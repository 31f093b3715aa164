"""The dominance model of coarticulation: phone targets blended by how strongly each phone holds the mouth."""
import logging

import numpy as np
import pytest
from helpers.phone_corpus import random_phone_labels

from talkmesh.core.errors import InputError
from talkmesh.core.settings import TrajectorySettings
from talkmesh.mmm import dominance, phones, synthesis
from talkmesh.mmm.dominance import fit_dominance
from talkmesh.mmm.phone_window import (
    CorrectedDominance, candidates, fit_phone_window, read_speech_model, sentence_error)

FPS = 25.0
# a closure that holds against its neighbours, and weak alveolars that take the shape of what surrounds them
TARGETS = {"SIL": [0.0, 0.0], "M": [-1.0, 0.3], "AA": [2.0, 0.0], "IY": [0.8, 1.0], "T": [0.6, 0.2], "N": [0.5, 0.4]}
STRENGTHS = {"SIL": 0.8, "M": 4.0, "AA": 1.0, "IY": 1.2, "T": 0.4, "N": 0.4}


def coarticulated_corpus(seed=0, sentences=40, decay_per_s=20.0, noise=0.01):
    """Frame phones, and parameters made by Cohen and Massaro's blend, written out segment by segment here."""
    rng = np.random.default_rng(seed)
    labels = random_phone_labels([phone for phone in TARGETS if phone != "SIL"], rng, sentences, lengths=(2, 8))
    runs = phones.segments(labels)
    parameters = np.zeros((len(labels), 2))
    for frame in range(len(labels)):
        time, total = (frame + 0.5) / FPS, 0.0
        for phone, start, stop in runs:
            middle, half = (start + stop) / (2 * FPS), 0.25 * (stop - start) / FPS   # a core of half the phone
            weight = STRENGTHS[phone] * np.exp(-decay_per_s * max(abs(time - middle) - half, 0.0))
            parameters[frame] += weight * np.array(TARGETS[phone])
            total += weight
        parameters[frame] /= total
    return np.array(labels), parameters + rng.normal(scale=noise, size=parameters.shape)


def test_it_learns_which_phones_hold_the_mouth_and_predicts_unseen_sentences():
    labels, parameters = coarticulated_corpus()
    _, sets = phones.corpus_split(labels)
    model, report = fit_dominance(parameters, labels, sets["train"], FPS)   # a sentence's silences read whole
    strength = dict(zip(model.phones, model.strengths))
    # made 10, measured 10.0
    assert 7 < strength["M"] / strength["T"] < 14 and 7 < strength["M"] / strength["N"] < 14, strength
    assert abs(model.decay_per_s - 20) < 3 and abs(model.core_fraction - 0.5) < 0.1, report  # measured 19.9, 0.50
    takes = [(0, len(labels))]
    error = sentence_error(model, parameters, labels, sets["test"], sets["train"], takes=takes)
    window, _ = fit_phone_window(parameters, labels, sets["train"], FPS, 0.36, tune_spans=sets["tune"])
    window_error = sentence_error(window, parameters, labels, sets["test"], sets["train"], takes=takes)
    # a linear window cannot make a weak phone's say depend on its neighbours' strengths
    assert error < 0.1 and error < 0.5 * window_error, (error, window_error)   # measured 0.024 and 0.289


def test_a_list_of_models_keeps_the_nearest_and_the_file_synthesizes_with_it(tmp_path):
    labels, parameters = coarticulated_corpus(seed=1)
    settings = TrajectorySettings(model=["phonemes", "phone_window", "dominance"], iterations=20)
    arrays, figures = synthesis.train_speech_model(parameters, labels, settings, fps=FPS)
    assert str(arrays["model"]) == "dominance" and figures["dominance_chosen"] == 1.0, figures
    assert figures["phone_window_chosen"] == 0.0
    assert figures["test_error_dominance"] < min(figures["test_error_phonemes"], figures["test_error_phone_window"])
    np.savez(tmp_path / "model.npz", **arrays)
    with np.load(tmp_path / "model.npz") as stored:
        model = read_speech_model(stored, tmp_path / "model.npz")
    _, sets = phones.corpus_split(labels)
    a, b = sets["test"][0]
    lo, hi = phones.whole_runs(labels, a, b)      # the sentence from silence to silence, as an utterance is
    assert lo < a and hi > b and set(labels[lo:a]) == set(labels[b:hi]) == {"SIL"}
    assert model.dimensions == 2
    assert np.abs(model.predict(labels[lo:hi])[a - lo:b - lo] - parameters[a:b]).max() < 0.1
    # the phoneme models stay in the file, for the viseme-lookup baseline
    assert "phoneme_means" in arrays
    # auto is the first two only
    chosen, _ = synthesis.train_speech_model(parameters, labels, TrajectorySettings(model="auto", iterations=20),
                                             fps=FPS)
    assert str(chosen["model"]) in ("phonemes", "phone_window")


def test_the_dominance_model_corrected_by_a_window_learns_what_the_blend_cannot_say(tmp_path):
    assert candidates(["phonemes", "dominance_window"]) == ("phonemes", "dominance", "dominance_window")
    labels, parameters = coarticulated_corpus(seed=5, sentences=60)
    # the second dimension also rises in the frames just before an /IY/: it depends on which phone comes next,
    # not on how strongly it holds the mouth, which no dominance function says
    upcoming = np.zeros(len(labels))
    for _, start, _ in (run for run in phones.segments(labels) if run[0] == "IY"):
        upcoming[max(start - 3, 0):start] = 0.4
    parameters[:, 1] += upcoming
    settings = TrajectorySettings(model=["phonemes", "dominance_window"], iterations=20)
    arrays, figures = synthesis.train_speech_model(parameters, labels, settings, fps=FPS)
    assert str(arrays["model"]) == "dominance_window" and figures["dominance_window_chosen"] == 1.0, figures
    # measured 0.131 against 0.199
    assert figures["test_error_dominance_window"] < 0.8 * figures["test_error_dominance"], figures
    np.savez(tmp_path / "model.npz", **arrays)
    with np.load(tmp_path / "model.npz") as stored:
        model = read_speech_model(stored, tmp_path / "model.npz")
    assert isinstance(model, CorrectedDominance) and model.dimensions == 2 and not model.reads_audio
    _, sets = phones.corpus_split(labels)
    a, b = sets["test"][0]
    lo, hi = phones.whole_runs(labels, a, b)
    np.testing.assert_allclose(model.predict(labels[lo:hi]),
                               model.dominance.predict(labels[lo:hi]) + model.correction.predict(labels[lo:hi]))
    assert np.abs(model.predict(labels[lo:hi])[a - lo:b - lo] - parameters[a:b]).max() < 0.3
    # where the dominance functions say it all, the tuned ridge keeps the correction from adding noise
    labels, parameters = coarticulated_corpus(seed=5, sentences=60)
    _, figures = synthesis.train_speech_model(parameters, labels, settings, fps=FPS)
    assert figures["test_error_dominance_window"] < 1.05 * figures["test_error_dominance"], figures  # 0.0241, 0.0241


def test_a_phone_the_corpus_never_showed_takes_one_of_its_class(caplog):
    labels, parameters = coarticulated_corpus(seed=2, sentences=20)
    _, sets = phones.corpus_split(labels)
    model, _ = fit_dominance(parameters, labels, sets["train"], FPS)
    with caplog.at_level(logging.WARNING, logger="talkmesh"):
        with_b = model.predict(np.array(["SIL"] * 5 + ["B"] * 4 + ["SIL"] * 5))
    with_m = model.predict(np.array(["SIL"] * 5 + ["M"] * 4 + ["SIL"] * 5))
    np.testing.assert_allclose(with_b, with_m)           # B, never seen, is animated as M (both bilabial)
    assert "'B' was never seen" in caplog.text


def test_bad_model_settings_and_empty_utterances_are_refused():
    with pytest.raises(ValueError, match="unknown speech model"):
        candidates(["phonemes", "dominant"])
    with pytest.raises(ValueError, match="unknown speech model"):
        candidates([])
    assert candidates("auto") == ("phonemes", "phone_window")
    labels, parameters = coarticulated_corpus(seed=3, sentences=10)
    _, sets = phones.corpus_split(labels)
    model, _ = fit_dominance(parameters, labels, sets["train"], FPS)
    with pytest.raises(InputError, match="zero length"):
        model.predict(np.array([], str))
    with pytest.raises(InputError, match="no training sentences"):
        fit_dominance(parameters, labels, [], FPS)


def test_a_long_utterance_blends_block_by_block_as_it_would_whole():
    labels, parameters = coarticulated_corpus(seed=4, sentences=10)
    _, sets = phones.corpus_split(labels)
    model, _ = fit_dominance(parameters, labels, sets["train"], FPS)
    long_labels = np.concatenate([labels] * 25)                 # 12,450 frames: 8 min at 25 fps, 13 blocks
    assert len(long_labels) > 10 * dominance.BLOCK_FRAMES
    blocks = model.predict(long_labels)
    with pytest.MonkeyPatch.context() as patch:                 # one block: every phone against every frame
        patch.setattr(dominance, "BLOCK_FRAMES", len(long_labels))
        patch.setattr(dominance, "REACH_S", np.inf)
        whole = model.predict(long_labels)
    np.testing.assert_allclose(blocks, whole, atol=1e-9)
