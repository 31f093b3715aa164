"""What the speech itself sounds like at each video frame: log mel energies, for the phone-window model.

The phones say which sound is made; the audio says how loud, how long and how open it was made in this very
utterance. The phone-window model (`talkmesh.mmm.phone_window`) may read both: each frame's features are then its
phones in a window and these energies at a few times around it.

- **Track**: `talkmesh.io.audio.BANDS` log mel energies of 25 ms Hann windows every 10 ms (60-7600 Hz), from the
  audio at 16 kHz.
- **Per frame**: the track averaged over the frame's own span, ``1 / fps`` about its centre ``(t + 0.5) / fps``.
- **Per take**: each band brought to mean 0 and spread 1 over the take (a recording's level and microphone, as a
  cepstral mean normalization takes them away), so a new utterance reads like the corpus's takes.

Measured when it was made (GRID speaker s1, the corpus's own 10 test takes, training data): the MMM's
synthesized inner-lip gap against the landmark detector on his video correlates 0.784 from the phones alone
(phone window 0.36 s), 0.806 with the energies at the frame, 0.823 with them at -2 .. 2 frames (worst take 0.644
-> 0.759). The MMM's own analysis of those frames reaches 0.848 against the detector.
"""
import numpy as np

from talkmesh.core.errors import InputError
from talkmesh.io.audio import TRACK_RATE, log_mel_track, read_audio
from talkmesh.mmm.phones import take_spans

SAMPLE_RATE = 16000
"""Rate the audio is read at, Hz."""

def frame_features(track, frame_count, fps):
    """The track averaged over each video frame's span.

    Parameters
    ----------
    track : (N, b) float
        :func:`log_mel_track`.
    frame_count : int
    fps : float

    Returns
    -------
    (frame_count, b) float64
        Frame ``t`` covers ``t / fps`` to ``(t + 1) / fps``; a frame past the audio's end takes its last rows.
    """
    track = np.asarray(track, np.float64)
    sums = np.vstack([np.zeros((1, track.shape[1])), np.cumsum(track, axis=0)])
    edges = np.arange(frame_count + 1) / float(fps) * TRACK_RATE
    first = np.clip(np.floor(edges[:-1]).astype(np.int64), 0, len(track) - 1)
    last = np.clip(np.ceil(edges[1:]).astype(np.int64), first + 1, len(track))
    return (sums[last] - sums[first]) / (last - first)[:, None]


def per_take_normalized(features, clip_starts=None):
    """Each band at mean 0 and spread 1 over each take. features (T, b); clip_starts (k,) int, first frames of
    the takes (default one take); returns (T, b) float64."""
    features = np.asarray(features, np.float64)
    out = np.empty_like(features)
    for start, stop in take_spans(len(features), clip_starts):
        take = features[start:stop]
        out[start:stop] = (take - take.mean(axis=0)) / (take.std(axis=0) + 1e-6)
    return out


def speech_features(audio_path, frame_count, fps, clip_starts=None):
    """The audio features of every video frame of a recording (a corpus or an utterance).

    Parameters
    ----------
    audio_path : str or Path
        Anything :func:`talkmesh.io.audio.read_audio` reads; frame ``t`` starts at ``t / fps`` s of it.
    frame_count : int
    fps : float
    clip_starts : (k,) int, optional
        First frame of each take of a corpus of many, each normalized on its own.

    Returns
    -------
    (frame_count, talkmesh.io.audio.BANDS) float64
    """
    samples, rate = read_audio(audio_path, sample_rate=SAMPLE_RATE)
    return per_take_normalized(frame_features(log_mel_track(samples, rate), frame_count, fps), clip_starts)


def for_model(model, audio_path, frame_count, fps=None, model_path="the speech model"):
    """An utterance's :func:`speech_features` when ``model`` reads audio (``model.reads_audio``), else None;
    ``fps`` defaults to the model's (the corpus's).

    Raises
    ------
    InputError
        Naming ``model_path``, when the model reads audio and ``audio_path`` is None.
    """
    if not getattr(model, "reads_audio", False):
        return None
    if audio_path is None:
        raise InputError(model_path, "is a phone window that reads the utterance's audio, and none was given",
                         "give the utterance's audio, or train with mmm.trajectory.audio_window_s: null")
    return speech_features(audio_path, frame_count, model.fps if fps is None else fps)
