"""Audio files: read any common format as mono float32 at one rate, write 16-bit WAV, take audio from video.

soundfile (libsndfile) reads WAV, FLAC, OGG and MP3; anything else (M4A, MP4, MKV, MPEG ...) is decoded
by the ffmpeg binary bundled with imageio-ffmpeg. Resampling uses scipy's polyphase filter.
"""
import math
import tempfile
from pathlib import Path

import numpy as np
import soundfile

from talkmesh.core.errors import InputError
from talkmesh.io.atomic import atomic_path

SILENCE_RMS = 1e-3  # -60 dBFS: quieter than any usable recording of speech


def read_audio(path, sample_rate=16000, silence_rms=SILENCE_RMS):
    """Read an audio (or video) file as mono samples at ``sample_rate``.

    Parameters
    ----------
    path : str or Path
        WAV (any bit depth), FLAC, MP3, M4A, or a video file with an audio stream.
    sample_rate : int
        Rate to convert to, in Hz.
    silence_rms : float
        Files whose RMS level (full scale 1.0) is below this are rejected as silent.

    Returns
    -------
    samples : (n,) float32
        Mono (the mean of the channels), in [-1, 1].
    sample_rate : int

    Raises
    ------
    InputError
        If the file is missing, unreadable, truncated, empty or silent.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "does not exist", "check the audio path")
    if path.stat().st_size == 0:
        raise InputError(path, "is an empty file (0 bytes)", "record or export the audio again")
    try:
        samples, native_rate = _read_with_soundfile(path)
    except (soundfile.LibsndfileError, RuntimeError, TypeError):
        samples, native_rate = _read_with_ffmpeg(path)
    if samples.size == 0:
        raise InputError(path, "contains no audio samples", "record or export the audio again")
    samples = samples.mean(axis=1) if samples.ndim == 2 else samples
    if native_rate != sample_rate:
        import scipy.signal  # only to resample: the module takes longer to import than a short file to read

        divisor = math.gcd(int(native_rate), int(sample_rate))
        samples = scipy.signal.resample_poly(samples, sample_rate // divisor, native_rate // divisor)
    samples = np.clip(samples, -1.0, 1.0).astype(np.float32)
    rms = float(np.sqrt(np.mean(np.square(samples, dtype=np.float64))))
    if rms < silence_rms:
        raise InputError(path, f"is silent (RMS level {rms:.2g} of full scale, below {silence_rms:g})",
                         "check the recording's input and volume, or give the right file")
    return samples, int(sample_rate)


def _read_with_soundfile(path):
    """(frames,) or (frames, channels) float64 and the native rate; InputError if the data is cut short."""
    with soundfile.SoundFile(str(path)) as audio:
        expected = audio.frames
        samples = audio.read(dtype="float64", always_2d=True)
        rate = audio.samplerate
    if path.suffix.lower() == ".wav":
        _check_wav_length(path)
    if len(samples) < expected:
        raise InputError(path, f"is truncated: {len(samples)} of {expected} samples could be read",
                         "copy or export the file again")
    return samples, rate


def _check_wav_length(path):
    """libsndfile quietly reads a cut-off WAV; compare the data chunk's declared size with the file."""
    with open(path, "rb") as handle:
        data = handle.read()
    if data[:4] != b"RIFF" or data[8:12] != b"WAVE":
        return
    position = 12
    while position + 8 <= len(data):
        chunk, size = data[position:position + 4], int.from_bytes(data[position + 4:position + 8], "little")
        if chunk == b"data":
            available = len(data) - position - 8
            # 0 and 0xFFFFFFFF mean "unknown length" (streamed WAV)
            if size not in (0, 0xFFFFFFFF) and available < size:
                raise InputError(path, f"is truncated: its header promises {size} bytes of audio, the file "
                                       f"holds {available}", "copy or export the file again")
            return
        position += 8 + size + (size & 1)


def _read_with_ffmpeg(path):
    """Decode with ffmpeg to a temporary float WAV; (frames, channels) float64 and the native rate."""
    from talkmesh.io.video import ffmpeg_message, probe, run_ffmpeg  # OpenCV comes with it: only when needed

    info = probe(path)
    if info["audio"] is None:
        raise InputError(path, "has no audio stream", "give a file with sound (WAV, FLAC, MP3, M4A or a video "
                                                      "with an audio track)")
    with tempfile.TemporaryDirectory() as folder:
        decoded = Path(folder) / "decoded.wav"
        result = run_ffmpeg(["-v", "error", "-i", path, "-map", "0:a:0", "-vn", "-c:a", "pcm_f32le", decoded])
        if result.returncode != 0 or result.stderr.strip():
            raise InputError(path, f"cannot be decoded (ffmpeg: {ffmpeg_message(result.stderr)})",
                             "check that it plays; re-export it as WAV or FLAC")
        samples, rate = soundfile.read(str(decoded), dtype="float64", always_2d=True)
    return samples, rate


def write_wav(path, samples, sample_rate):
    """Write 16-bit PCM WAV atomically.

    Parameters
    ----------
    path : str or Path
    samples : (n,) or (n, channels) float
        In [-1, 1]; values outside are clipped.
    sample_rate : int
    """
    samples = np.clip(np.asarray(samples, dtype=np.float64), -1.0, 1.0)
    with atomic_path(path) as temporary:
        soundfile.write(str(temporary), samples, int(sample_rate), subtype="PCM_16", format="WAV")


def extract_audio(video_path, wav_path, sample_rate=16000):
    """Write the first audio stream of a video as a mono 16-bit WAV at ``sample_rate``.

    Raises
    ------
    InputError
        If the video is unreadable or has no audio stream.
    """
    from talkmesh.io.video import ffmpeg_message, probe, run_ffmpeg

    if probe(video_path)["audio"] is None:
        raise InputError(video_path, "has no audio stream",
                         "give a video with sound, or give the speech as a separate audio file")
    with atomic_path(wav_path) as temporary:
        result = run_ffmpeg(["-y", "-v", "error", "-i", video_path, "-map", "0:a:0", "-vn", "-ac", "1",
                             "-ar", int(sample_rate), "-c:a", "pcm_s16le", "-fflags", "+bitexact",
                             "-flags:a", "+bitexact", "-map_metadata", "-1", temporary])
        if result.returncode != 0:
            raise InputError(video_path, f"its audio cannot be decoded (ffmpeg: {ffmpeg_message(result.stderr)})",
                             "check that it plays; re-export it")


# ---------------------------------------------------------------------------------------------------------
# Log mel energies (the phone-window model's audio features, the speaker aligner's cepstra)


TRACK_RATE = 100
"""Log mel vectors per second of audio (`log_mel_track`)."""

BANDS = 24
"""Mel bands of `log_mel_track` by default, from 60 to 7600 Hz."""

WINDOW_S = 0.025
"""Length of each analysis window, seconds."""

_FFT_SIZE = 512
_POWER_FLOOR = 1e-8  # about -80 dB of full scale: digital silence (synthetic speech) stays finite


def mel_filterbank(bands=BANDS, sample_rate=16000, fft_size=_FFT_SIZE, low_hz=60.0, high_hz=7600.0):
    """(bands, fft_size // 2 + 1) float64: triangular filters equally spaced on the mel scale."""
    def mel(hz):
        return 2595.0 * np.log10(1.0 + hz / 700.0)

    edges = 700.0 * (10.0 ** (np.linspace(mel(low_hz), mel(high_hz), bands + 2) / 2595.0) - 1.0)
    frequencies = np.fft.rfftfreq(fft_size, 1.0 / sample_rate)
    low, centre, high = edges[:-2, None], edges[1:-1, None], edges[2:, None]
    return np.clip(np.minimum((frequencies - low) / (centre - low), (high - frequencies) / (high - centre)), 0, None)


def log_mel_track(samples, sample_rate=16000, bands=BANDS):
    """Log mel energies of mono samples every ``1 / TRACK_RATE`` s.

    Parameters
    ----------
    samples : (n,) float
        Mono audio in [-1, 1] at ``sample_rate``.

    Returns
    -------
    (N, bands) float64
        Row ``k`` analyses the window centred at ``k / TRACK_RATE`` s; ``N = n // hop + 1``.
    """
    samples = np.asarray(samples, np.float64)
    hop, length = sample_rate // TRACK_RATE, int(round(WINDOW_S * sample_rate))
    count = len(samples) // hop + 1
    padded = np.pad(samples, (length // 2, length // 2 + hop))
    windows = np.lib.stride_tricks.sliding_window_view(padded, length)[::hop][:count] * np.hanning(length)
    power = np.abs(np.fft.rfft(windows, _FFT_SIZE)) ** 2
    return np.log(power @ mel_filterbank(bands, sample_rate).T + _POWER_FLOOR)
