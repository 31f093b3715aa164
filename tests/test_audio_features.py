"""The audio's log mel energies per video frame, and the phone-window model that reads them beside the phones."""
import dataclasses

import numpy as np
import pytest
from helpers.phone_corpus import smoothed_phone_corpus

from talkmesh.core.errors import InputError
from talkmesh.core.settings import TrajectorySettings
from talkmesh.io import audio
from talkmesh.io.audio import write_wav
from talkmesh.mmm import audio_features, phones, synthesis
from talkmesh.mmm.phone_window import fit_phone_window, read_speech_model

RATE = audio_features.SAMPLE_RATE


def tone(hz, seconds, start_s=0.0, level=0.3):
    """A sine of ``hz`` that starts at ``start_s``, over a faint noise floor. (n,) float64"""
    time = np.arange(int(seconds * RATE)) / RATE
    noise = np.random.default_rng(0).normal(0, 1e-4, len(time))
    return np.where(time >= start_s, level * np.sin(2 * np.pi * hz * time), 0.0) + noise


def test_a_tone_lights_the_band_of_its_frequency_from_the_frame_it_starts():
    track = audio.log_mel_track(tone(1000.0, 2.0, start_s=1.0))
    assert track.shape == (2 * RATE // 160 + 1, audio.BANDS)
    filters = audio.mel_filterbank()
    band = int(np.argmax(filters[:, round(1000.0 / (RATE / 512))]))
    assert int(np.argmax(track[150])) == band  # at 1.5 s the 1 kHz band is the loudest
    frames = audio_features.frame_features(track, 50, 25.0)  # 2 s of 25 fps video
    assert frames.shape == (50, audio.BANDS)
    loud = frames[:, band] > frames[:, band].min() + 0.5 * np.ptp(frames[:, band])
    assert not loud[:24].any() and loud[26:].all()  # the tone starts at frame 25


def test_frame_features_average_each_frame_s_own_span():
    track = np.repeat(np.arange(10.0)[:, None], 2, axis=1)  # 100 ms of 10 ms rows
    frames = audio_features.frame_features(track, 2, 20.0)  # two 50 ms frames
    np.testing.assert_allclose(frames[:, 0], [2.0, 7.0])  # rows 0-4 and 5-9
    past_the_end = audio_features.frame_features(track, 4, 20.0)
    np.testing.assert_allclose(past_the_end[2:, 0], [9.0, 9.0])  # the audio's last row held


def test_each_take_is_normalized_on_its_own():
    rng = np.random.default_rng(1)
    features = np.vstack([rng.normal(5, 3, (40, 4)), rng.normal(-2, 0.5, (30, 4))])
    normalized = audio_features.per_take_normalized(features, clip_starts=[0, 40])
    for take in (normalized[:40], normalized[40:]):
        np.testing.assert_allclose(take.mean(axis=0), 0, atol=1e-9)
        np.testing.assert_allclose(take.std(axis=0), 1, atol=1e-4)


def test_speech_features_read_an_audio_file_per_video_frame(tmp_path):
    write_wav(tmp_path / "speech.wav", tone(440.0, 1.0, start_s=0.5).astype(np.float32), RATE)
    features = audio_features.speech_features(tmp_path / "speech.wav", 30, 29.97)
    assert features.shape == (30, audio.BANDS) and np.isfinite(features).all()
    assert features[20:].mean() > features[:14].mean()  # louder once the tone starts, 0.5 s = frame 15


TARGETS = {"SIL": [0.0, 0.0], "M": [-1.0, 0.2], "AA": [2.0, 0.0], "IY": [0.8, 1.0], "UW": [0.3, -1.0]}


def loud_and_soft_corpus():
    """Frame phones and parameters whose mouth opens by how loud each vowel was said, which the phones cannot
    tell and the audio features (here, the loudness itself in one band, noise in the others) can."""
    labels, parameters = smoothed_phone_corpus(TARGETS, 0, 40, noise=0.02, lead=0)
    rng = np.random.default_rng(3)
    loudness = np.zeros(len(labels))
    for phone, start, stop in phones.segments(labels):
        if phone in ("AA", "IY", "UW"):
            loudness[start:stop] = rng.uniform(-1, 1)
    parameters = parameters.copy()
    parameters[:, 0] += 0.8 * loudness
    audio = np.column_stack([loudness + rng.normal(0, 0.05, len(labels)), rng.normal(0, 1, (len(labels), 3))])
    return labels, parameters, audio


def test_the_phone_window_reads_how_loud_a_vowel_was_said_and_keeps_it_in_the_file(tmp_path):
    labels, parameters, audio = loud_and_soft_corpus()
    settings = TrajectorySettings(model="phone_window", iterations=5, audio_window_s=None)
    _, phones_only = synthesis.train_speech_model(parameters, labels, settings, fps=25.0, audio=audio)
    arrays, with_audio = synthesis.train_speech_model(parameters, labels,
                                                      dataclasses.replace(settings, audio_window_s=0.08), fps=25.0,
                                                      audio=audio)
    # measured 0.039 against 0.254
    assert with_audio["test_error_phone_window"] < 0.3 * phones_only["test_error_phone_window"]
    np.savez(tmp_path / "model.npz", **arrays)
    with np.load(tmp_path / "model.npz") as stored:
        model = read_speech_model(stored, tmp_path / "model.npz")
    assert model.reads_audio and np.allclose(model.audio_offsets_s, [-0.08, -0.04, 0.0, 0.04, 0.08])
    _, sets = phones.corpus_split(labels)
    a, b = sets["test"][0]
    assert np.abs(model.predict(labels[a:b], audio=audio[a:b]) - parameters[a:b]).max() < 0.3
    with pytest.raises(ValueError, match="reads the utterance's audio"):
        model.predict(labels[a:b])
    # an utterance without its audio is told which model file wants it
    with pytest.raises(InputError, match="model.npz.*reads the utterance's audio.*audio_window_s: null"):
        audio_features.for_model(model, None, b - a, 25.0, tmp_path / "model.npz")


def test_without_audio_window_the_model_reads_the_phones_alone():
    labels, parameters, audio = loud_and_soft_corpus()
    _, sets = phones.corpus_split(labels)
    model, _ = fit_phone_window(parameters, labels, sets["train"], 25.0, 0.2, ridges=(3.0,), audio=audio)
    assert not model.reads_audio
    assert audio_features.for_model(model, None, 10, 25.0) is None

