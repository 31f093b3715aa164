"""Audio reading (formats, rates, channels, bit depths), writing, extraction from video, and bad input."""

import numpy as np
import pytest
import soundfile
from conftest import real_data

from talkmesh.core.errors import InputError
from talkmesh.io import audio, video


def tone(duration_s, rate, channels=1, frequency=440.0, amplitude=0.3):
    """(n,) or (n, channels) float64 sine."""
    t = np.arange(int(duration_s * rate)) / rate
    wave = amplitude * np.sin(2 * np.pi * frequency * t)
    return wave if channels == 1 else np.stack([wave] * channels, axis=1)


@pytest.mark.parametrize("rate, channels, subtype, suffix", [
    (44100, 2, "PCM_16", ".wav"), (16000, 1, "PCM_U8", ".wav"), (22050, 1, "PCM_24", ".flac"),
    (48000, 2, "FLOAT", ".wav"),
])
def test_read_audio_converts_to_mono_at_the_requested_rate(tmp_path, rate, channels, subtype, suffix):
    path = tmp_path / f"tone{suffix}"
    soundfile.write(path, tone(1.5, rate, channels), rate, subtype=subtype)
    samples, sample_rate = audio.read_audio(path, sample_rate=16000)
    assert sample_rate == 16000 and samples.dtype == np.float32 and samples.shape == (24000,)
    rms = np.sqrt(np.mean(samples[1000:-1000] ** 2))
    assert rms == pytest.approx(0.3 / np.sqrt(2), rel=0.02)
    spectrum = np.abs(np.fft.rfft(samples))
    assert np.argmax(spectrum) * 16000 / len(samples) == pytest.approx(440, abs=2)


def test_write_then_read_round_trips(tmp_path):
    path = tmp_path / "out" / "speech.wav"
    audio.write_wav(path, tone(1.0, 16000), 16000)
    info = soundfile.info(path)
    assert (info.samplerate, info.channels, info.subtype) == (16000, 1, "PCM_16")
    samples, _ = audio.read_audio(path)
    np.testing.assert_allclose(samples, tone(1.0, 16000), atol=1e-4)
    assert [p.name for p in path.parent.iterdir()] == ["speech.wav"]  # no temporary left behind


def test_read_audio_decodes_m4a_through_ffmpeg(tmp_path):
    wav, m4a = tmp_path / "tone.wav", tmp_path / "tone.m4a"
    audio.write_wav(wav, tone(1.0, 44100, channels=2), 44100)
    assert video.run_ffmpeg(["-i", wav, "-c:a", "aac", m4a]).returncode == 0
    samples, rate = audio.read_audio(m4a)
    assert rate == 16000 and abs(len(samples) - 16000) < 1100  # AAC frames round the length


def test_silent_audio_is_an_input_error(tmp_path):
    path = tmp_path / "silence.wav"
    audio.write_wav(path, np.zeros(16000), 16000)
    with pytest.raises(InputError, match="silence.wav: is silent"):
        audio.read_audio(path)


@pytest.mark.parametrize("make, message", [
    (lambda p: p.write_bytes(b""), "empty file"),
    (lambda p: soundfile.write(p, np.zeros(0), 16000), "no audio samples"),
    (lambda p: p.write_text("this is a text file, not audio\n" * 20), "not a readable"),
])
def test_unusable_files_are_input_errors(tmp_path, make, message):
    path = tmp_path / "bad.wav"
    make(path)
    with pytest.raises(InputError, match=f"bad.wav: .*{message}"):
        audio.read_audio(path)


@pytest.mark.parametrize("suffix", [".wav", ".flac"])
def test_truncated_audio_is_an_input_error(tmp_path, suffix):
    whole, cut = tmp_path / f"whole{suffix}", tmp_path / f"cut{suffix}"
    soundfile.write(whole, tone(2.0, 44100, 2), 44100)
    data = whole.read_bytes()
    cut.write_bytes(data[:len(data) // 2])
    with pytest.raises(InputError, match=f"cut{suffix}: .*(truncated|cannot be decoded)"):
        audio.read_audio(cut)


def test_extract_audio_from_video_and_refuse_video_without_sound(tmp_path):
    silent_video = tmp_path / "picture.mp4"
    with video.VideoWriter(silent_video, 25, (64, 48)) as writer:
        for index in range(25):
            writer.write(np.full((48, 64, 3), index * 8, np.uint8))
    wav = tmp_path / "speech.wav"
    audio.write_wav(wav, tone(1.0, 22050), 22050)
    with_sound = tmp_path / "with_sound.mp4"
    video.mux_audio(silent_video, wav, with_sound)
    extracted = tmp_path / "extracted.wav"
    audio.extract_audio(with_sound, extracted)
    info = soundfile.info(extracted)
    assert (info.samplerate, info.channels) == (16000, 1) and info.duration == pytest.approx(1.0, abs=0.03)
    with pytest.raises(InputError, match="picture.mp4: has no audio stream"):
        audio.extract_audio(silent_video, tmp_path / "none.wav")
    assert not (tmp_path / "none.wav").exists()


@pytest.mark.data
def test_every_speech_file_of_the_data_reads():
    files = sorted(p for p in real_data("speech").rglob("*") if p.suffix in (".wav", ".flac"))
    assert files, "no .wav or .flac in the real data's speech/"
    for path in files:
        samples, rate = audio.read_audio(path)
        assert rate == 16000 and len(samples) > 8000 and np.abs(samples).max() > 0.01, path
        assert len(samples) / rate == pytest.approx(soundfile.info(path).duration, abs=0.01)


@pytest.mark.data
def test_grid_clips_audio_reads():
    files = sorted(real_data("video", "grid").glob("*.mpg"))
    assert files, "no GRID clips (.mpg) in the real data's video/grid/"
    for path in files:
        samples, rate = audio.read_audio(path)
        assert rate == 16000 and len(samples) / rate == pytest.approx(3.0, abs=0.05), path
