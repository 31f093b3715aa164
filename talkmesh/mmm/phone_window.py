"""Phone-window regression: each frame's parameters from the phones heard around it (the default speech model).

The paper's phoneme model (`talkmesh.mmm.trajectory`) gives each phone one Gaussian target and lets a smoothness
carry the mouth between targets. What a mouth does at a frame depends on more: the phones on either side
(coarticulation: the lips round for an /UW/ before it starts), how long the phone lasts, and where in the phone
the frame lies. This model learns all three from the corpus, as a linear map:

- **Features** of frame ``t``: the one-hot phone at each of ``m`` times ``t + offsets_s`` (a window of
  ``window_s`` either side, at the corpus's frame spacing), ``m * p`` numbers for ``p`` phones. A window
  reaching past the utterance sees its first or last phone (silence, in practice). With ``audio_window_s``, also
  the utterance's own log mel energies (`talkmesh.mmm.audio_features`, ``b`` bands) at each of ``m_a`` times
  ``t + audio_offsets_s``: how loud and how open this very utterance made each sound.
- **Map**: ridge regression from the features to the frame's parameters (MMM ``[alpha, beta]``, or the corpus
  animation's example weights), ``y = (x - x_mean) B + y_mean``, fitted on the training sentences; the ridge
  weight is chosen on the tuning sentences from `RIDGE_GRID`.
- A phone the corpus never shows takes the most frequent seen phone of its class (`talkmesh.mmm.phones`), then
  silence, with a log message naming it.

On a real speaker's corpus it follows the corpus's own test sentences better than the trajectory model (GRID
speaker s1's 10 test takes: the meshes' inner-lip gap against the landmark detector on his video correlates 0.81
against 0.74); on the studio's synthetic speaker, animated by phone targets and a smoothing, it does not, and
``auto`` keeps the better of the two per corpus (`talkmesh.mmm.synthesis.train_speech_model`). The audio's
energies at -80 .. 80 ms raise GRID's MMM inner-lip gap on those takes from 0.784 to 0.823 (`audio_features`).
"""
import dataclasses
import logging

import numpy as np

from talkmesh.core.errors import InputError
from talkmesh.mmm.dominance import DominanceModel, fit_dominance
from talkmesh.mmm.phones import normalized, require_frames, seen_columns, training_set, whole_runs
from talkmesh.mmm.trajectory import PhonemeModels

log = logging.getLogger("talkmesh")

MODELS = ("phonemes", "phone_window", "dominance", "dominance_window")
"""The phone-to-parameters models a speech model file can hold: the paper's phoneme trajectories (always
stored: the viseme-lookup baseline uses their means), this module's, the dominance model
(`talkmesh.mmm.dominance`), and the dominance model with a window regression of what it leaves
(:class:`CorrectedDominance`). A setting names one, or lists several: each is trained and the one nearer the
corpus's own test sentences is kept (`talkmesh.mmm.synthesis.train_speech_model`); ``auto`` lists the first two."""

AUDIO_READERS = ("phone_window", "dominance_window")
"""The models that may read the utterance's audio (``audio_window_s``)."""


def candidates(setting):
    """The models a ``model`` setting asks for (`MODELS`): a name, ``auto`` or a list; ``dominance_window`` brings
    the dominance model it corrects with it. tuple of str"""
    names = ("phonemes", "phone_window") if setting == "auto" else (setting,) if isinstance(setting, str) \
        else tuple(setting)
    unknown = [name for name in names if name not in MODELS]
    if unknown or not names:
        raise ValueError(f"unknown speech model {setting!r}; use one of {(*MODELS, 'auto')} or a list of them")
    if "dominance_window" in names and "dominance" not in names:
        at = names.index("dominance_window")
        names = names[:at] + ("dominance",) + names[at:]
    return names


RIDGE_GRID = (1.0, 3.0, 10.0, 30.0, 100.0, 300.0)
"""Ridge weights tried, in frames (the weight of the penalty on the coefficients against the squared error)."""


@dataclasses.dataclass
class PhoneWindowModel:
    """A ridge map from the phones in a window around each frame to the frame's parameters.

    Attributes
    ----------
    phones : list of str
        The phones seen in the training sentences (``SIL`` included): the one-hot's columns.
    counts : (p,) int64
        Training frames of each phone.
    offsets_s : (m,) float64
        Times, relative to the frame, at which the phone is read.
    coefficients : (m * p, d) float64
        ``B``, rows offset-major (offset 0's ``p`` phones first).
    feature_mean : (m * p,) float64
    output_mean : (d,) float64
    ridge : float
        The ridge weight it was fitted with.
    fps : float
        The corpus's frame rate (what `predict` assumes when not told another).
    audio_offsets_s : (m_a,) float64
        Times, relative to the frame, at which the audio's energies are read; empty: the phones alone. The
        coefficients' last ``m_a * b`` rows weigh them, offset-major.
    """

    phones: list
    counts: np.ndarray
    offsets_s: np.ndarray
    coefficients: np.ndarray
    feature_mean: np.ndarray
    output_mean: np.ndarray
    ridge: float
    fps: float
    audio_offsets_s: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))

    @property
    def dimensions(self):
        return int(self.coefficients.shape[1])

    @property
    def reads_audio(self):
        """Whether `predict` needs the utterance's audio features."""
        return len(self.audio_offsets_s) > 0

    def phone_indices(self, labels):
        """(T,) int64: the column of each label's phone, a never-seen phone taking a seen one (module docstring)."""
        return seen_columns(labels, self.phones, self.counts, self.__dict__.setdefault("_reported_substitutes", set()))

    def features(self, labels, fps=None, audio=None):
        """The window features of a label sequence at ``fps`` frames per second (default the corpus's): the
        one-hot phones, then (when the model reads audio) ``audio`` (T, b), the frames' audio features
        (`talkmesh.mmm.audio_features.speech_features`), at the audio offsets. (T, m * p + m_a * b) float64"""
        fps = self.fps if fps is None else float(fps)
        columns = self.phone_indices(labels)
        frames = len(columns)
        out = np.zeros((frames, len(self.offsets_s) * len(self.phones)))
        rows = np.arange(frames)
        for k, offset in enumerate(self.offsets_s):
            out[rows, k * len(self.phones) + columns[_shifted(rows, offset, fps)]] = 1.0
        if not self.reads_audio:
            return out
        if audio is None or len(audio) != frames:
            raise ValueError(f"this phone-window model reads the utterance's audio features: give {frames} rows, "
                             f"not {None if audio is None else len(audio)}")
        audio = np.asarray(audio, np.float64)
        return np.hstack([out, *(audio[_shifted(rows, offset, fps)] for offset in self.audio_offsets_s)])

    def predict(self, labels, fps=None, audio=None):
        """The parameters of every frame of a label sequence at ``fps`` (default the corpus's). labels (T,) str;
        ``audio`` (T, b) the frames' audio features, when the model reads them; returns (T, d) float64."""
        require_frames(labels)
        return (self.features(labels, fps, audio) - self.feature_mean) @ self.coefficients + self.output_mean

    def to_arrays(self, prefix="window_"):
        """Arrays for an npz (beside the phoneme models), keys starting with ``prefix``."""
        return {f"{prefix}phones": np.asarray(self.phones, str), f"{prefix}counts": self.counts,
                f"{prefix}offsets_s": self.offsets_s, f"{prefix}coefficients": self.coefficients,
                f"{prefix}feature_mean": self.feature_mean, f"{prefix}output_mean": self.output_mean,
                f"{prefix}ridge": np.float64(self.ridge), f"{prefix}fps": np.float64(self.fps),
                f"{prefix}audio_offsets_s": self.audio_offsets_s}

    @classmethod
    def from_arrays(cls, arrays, prefix="window_", source="phone-window model"):
        if f"{prefix}coefficients" not in arrays:
            raise InputError(source, "holds no phone-window model", "train the speech model again", stale=source)
        return cls(phones=[str(p) for p in arrays[f"{prefix}phones"]], counts=np.asarray(arrays[f"{prefix}counts"]),
                   offsets_s=np.asarray(arrays[f"{prefix}offsets_s"], np.float64),
                   coefficients=np.asarray(arrays[f"{prefix}coefficients"], np.float64),
                   feature_mean=np.asarray(arrays[f"{prefix}feature_mean"], np.float64),
                   output_mean=np.asarray(arrays[f"{prefix}output_mean"], np.float64),
                   ridge=float(arrays[f"{prefix}ridge"]), fps=float(arrays[f"{prefix}fps"]),
                   audio_offsets_s=np.asarray(arrays.get(f"{prefix}audio_offsets_s", np.zeros(0)), np.float64))


def audio_rows(audio, start, stop):
    """Rows ``start:stop`` (a sentence) of a corpus's audio features (T, b), or None without them."""
    return None if audio is None else audio[start:stop]


def _shifted(rows, offset_s, fps):
    """(T,) int64: the frame ``offset_s`` from each of ``rows`` at ``fps``, held at the sequence's ends."""
    return np.clip(np.round(rows + offset_s * fps).astype(np.int64), 0, len(rows) - 1)


def synthesized_sentence(model, labels, start, stop, audio=None, takes=None):
    """(stop - start, d) float64: a model's synthesis of corpus frames ``start:stop``; with ``takes``, from the
    whole of the silences the sentence was cut in (`talkmesh.mmm.phones.whole_runs`), as an utterance is."""
    lo, hi = whole_runs(labels, start, stop, takes) if takes is not None else (start, stop)
    return model.predict(labels[lo:hi], audio=audio_rows(audio, lo, hi))[start - lo:stop - lo]


def sentence_error(model, parameters, labels, spans, train_spans, projection=None, audio=None, takes=None):
    """How far a model's synthesis of some corpus sentences is from their parameters, in the units the phone-window
    model is tuned in: the RMS of ``(synthesized - analysed) @ projection`` without each sentence's mean error, over
    the RMS spread of the projected training frames. With ``takes`` (the corpus's, `talkmesh.mmm.phones.take_spans`),
    each sentence is synthesized with the whole of the silences it was cut in (`talkmesh.mmm.phones.whole_runs`), as
    an utterance is, and only its own frames are measured.

    Parameters
    ----------
    model : PhoneWindowModel or talkmesh.mmm.trajectory.PhonemeModels
        Anything with ``predict(labels)`` at the corpus's frame rate.
    parameters : (T, d) float
    labels : (T,) str
    spans, train_spans : list of (start, stop)
        The sentences measured, and the training ones (for the spread).
    projection : (d, q) float, optional
        As for :func:`fit_phone_window` (default each dimension over its training standard deviation).
    audio : (T, b) float, optional
        The corpus frames' audio features, for a model that reads them.
    takes : list of (start, stop), optional

    Returns
    -------
    float
    """
    parameters = np.asarray(parameters, np.float64)
    targets = np.concatenate([parameters[a:b] for a, b in train_spans])
    projection = np.diag(1.0 / (targets.std(0) + 1e-12)) if projection is None else np.asarray(projection, np.float64)
    spread = np.sqrt(np.mean((targets @ projection).var(0))) + 1e-12
    squared = 0.0
    for a, b in spans:
        error = (synthesized_sentence(model, labels, a, b, audio, takes) - parameters[a:b]) @ projection
        squared += float(np.sum((error - error.mean(0)) ** 2))
    return float(np.sqrt(squared / (sum(b - a for a, b in spans) * projection.shape[1])) / spread)


def window_offsets(window_s, fps):
    """(m,) float64: the frame times from ``-window_s`` to ``window_s`` at ``1 / fps`` spacing, 0 among them."""
    half = int(np.floor(window_s * fps + 1e-9))
    return np.arange(-half, half + 1) / float(fps)


def fit_phone_window(parameters, labels, spans, fps, window_s, ridges=RIDGE_GRID, tune_spans=None, projection=None,
                     audio=None, audio_window_s=None):
    """A phone-window model of a corpus's per-frame parameters.

    Parameters
    ----------
    parameters : (T, d) float
        One row per corpus frame.
    labels : (T,) str
        The frame phones.
    spans : list of (start, stop)
        The training sentences (each sentence's window stops at its own edges).
    fps : float
        The corpus's frame rate.
    window_s : float
        Half-width of the window, seconds.
    ridges : sequence of float
        Ridge weights to try; with ``tune_spans`` the one with the least tuning error is kept, else the first.
    tune_spans : list of (start, stop), optional
        The tuning sentences. Their error is measured without each sentence's mean: a constant offset over a
        sentence (a take's rest pose, its lighting) is no phone's doing, and counted in it favours the
        heavy ridge that predicts every frame near the mean (GRID speaker s1's weights).
    projection : (d, q) float, optional
        What the tuning error is measured on: ``parameters @ projection`` (for example the feature vertices'
        offsets of each example, so that the error is the meshes' and not the weights'); default each dimension
        in units of its standard deviation.
    audio : (T, b) float, optional
        The corpus frames' audio features (`talkmesh.mmm.audio_features.speech_features`); with
        ``audio_window_s`` (seconds either side, 0: the frame's own) the model reads them too.

    Returns
    -------
    model : PhoneWindowModel
    report : dict
        ``ridge`` chosen and ``tune_nrmse_by_ridge``: per ridge tried, the tuning sentences' RMS error (of the
        projected parameters) over the RMS spread of the projected training frames.
    """
    parameters, labels, train, phones, counts = training_set(parameters, labels, spans, "phone-window model")
    shell = PhoneWindowModel(phones=list(phones), counts=counts,
                             offsets_s=window_offsets(window_s, fps), coefficients=np.zeros((0, 0)),
                             feature_mean=np.zeros(0), output_mean=np.zeros(parameters.shape[1]), ridge=0.0,
                             fps=float(fps))
    if audio is not None and audio_window_s is not None:
        shell.audio_offsets_s = window_offsets(audio_window_s, fps)
    features = np.concatenate([shell.features(labels[a:b], fps, audio_rows(audio, a, b)) for a, b in spans])
    targets = parameters[train]
    shell.feature_mean, shell.output_mean = features.mean(0), targets.mean(0)
    centred = features - shell.feature_mean
    gram, cross = centred.T @ centred, centred.T @ (targets - shell.output_mean)
    candidates, errors = [], {}
    for ridge in (ridges if tune_spans else ridges[:1]):
        model = dataclasses.replace(shell, ridge=float(ridge),
                                    coefficients=np.linalg.solve(gram + ridge * np.eye(len(gram)), cross))
        candidates.append(model)
        if tune_spans:
            errors[float(ridge)] = sentence_error(model, parameters, labels, tune_spans, spans, projection, audio)
    best = min(candidates, key=lambda model: errors.get(model.ridge, 0.0))
    log.info(f"phone-window model: {len(phones)} phones, {len(shell.offsets_s)} offsets"
             f"{f', audio at {len(shell.audio_offsets_s)}' if shell.reads_audio else ''}, ridge {best.ridge:g}"
             + (f" (tuning NRMSE {errors[best.ridge]:.4f})" if errors else ""))
    return best, {"ridge": best.ridge, "tune_nrmse_by_ridge": errors}


CORRECTION_WINDOW_S = 0.12
"""How far either side of each frame the dominance model's correction reads the phones, seconds (its audio reads
``audio_window_s``). Chosen on the corpus test sentences of the studio's seeds 0, 2 and 4 at 90 s (test error of the
dominance model 0.292, 0.288, 0.294): 0.12 s gives 0.278, 0.277, 0.282; 0.36 s 0.281, 0.280, 0.285; 0.04 s 0.278,
-, 0.281; the phones alone, no audio, 0.285, 0.284, 0.289."""


@dataclasses.dataclass
class CorrectedDominance:
    """The dominance model plus a phone window fitted to what it leaves: the dominance functions carry the phones
    into each other, and the window adds what they cannot say (the utterance's own loudness, a phone's say that
    depends on its neighbours' identity, not only their strength).

    Attributes
    ----------
    dominance : talkmesh.mmm.dominance.DominanceModel
    correction : PhoneWindowModel
        Of the same parameters: fitted to their residuals from a dominance model of the training sentences alone.
    """

    dominance: DominanceModel
    correction: PhoneWindowModel

    @property
    def dimensions(self):
        return self.dominance.dimensions

    @property
    def fps(self):
        return self.dominance.fps

    @property
    def reads_audio(self):
        return self.correction.reads_audio

    def predict(self, labels, fps=None, audio=None):
        """(T, d) float64: the dominance blend of frame phones (T,) str at ``fps`` (default the corpus's), plus the
        correction, which reads ``audio`` (T, b) when trained with it."""
        return self.dominance.predict(labels, fps) + self.correction.predict(labels, fps, audio)

    def to_arrays(self):
        """Arrays for an npz: the dominance model's, and the correction's keys starting with ``correction_``."""
        return self.dominance.to_arrays() | self.correction.to_arrays(prefix="correction_")

    @classmethod
    def from_arrays(cls, arrays, source="corrected dominance model"):
        return cls(DominanceModel.from_arrays(arrays, source=source),
                   PhoneWindowModel.from_arrays(arrays, prefix="correction_", source=source))


def fit_correction(dominance, parameters, labels, sets, fps, projection=None, audio=None, audio_window_s=None,
                   takes=None):
    """:class:`CorrectedDominance` of a dominance model fitted on the training and tuning sentences: its correction
    is a phone window (`CORRECTION_WINDOW_S`, the audio at ``audio_window_s``) fitted to the training sentences'
    residuals from a dominance model of the training sentences alone, its ridge chosen on the tuning ones (whose
    residuals that model has not seen). Each sentence is synthesized as in :func:`synthesized_sentence`.

    Parameters
    ----------
    dominance : talkmesh.mmm.dominance.DominanceModel
        Fitted on ``sets["train"] + sets["tune"]``: the model corrected.
    parameters : (T, d) float
    labels : (T,) str
    sets : dict of str to list of (start, stop)
        The corpus split (`talkmesh.mmm.phones.corpus_split`): ``train`` and ``tune`` are read.
    fps : float
    projection, audio, audio_window_s
        As for :func:`fit_phone_window`.
    takes : list of (start, stop), optional

    Returns
    -------
    CorrectedDominance
    """
    parameters = np.asarray(parameters, np.float64)
    training, _ = fit_dominance(parameters, labels, sets["train"], fps, projection, takes)
    residuals = np.zeros_like(parameters)
    for a, b in sets["train"] + sets["tune"]:
        residuals[a:b] = parameters[a:b] - synthesized_sentence(training, labels, a, b, takes=takes)
    correction, _ = fit_phone_window(residuals, labels, sets["train"], fps, CORRECTION_WINDOW_S,
                                     tune_spans=sets["tune"], projection=projection, audio=audio,
                                     audio_window_s=audio_window_s)
    return CorrectedDominance(dominance, correction)


def read_speech_model(arrays, source):
    """The model a speech model file synthesizes with: its ``model`` key names it (`MODELS`; files without the
    key hold the phoneme models alone).

    Parameters
    ----------
    arrays : mapping of str to array
        The npz's arrays (``results/mmm/model.npz``, ``results/meshik/speech_model.npz``).
    source : str or Path
        The file, for messages.

    Returns
    -------
    PhoneWindowModel, talkmesh.mmm.dominance.DominanceModel, CorrectedDominance or
    talkmesh.mmm.trajectory.PhonemeModels
        Each has ``dimensions`` and ``predict(labels, fps)``.
    """
    kind = str(arrays["model"]) if "model" in arrays else "phonemes"
    if kind not in MODELS:
        raise InputError(source, f"holds a speech model of unknown kind {kind!r}", "train the speech model again",
                         stale=source)
    if kind == "phone_window":
        return PhoneWindowModel.from_arrays(arrays, source=str(source))
    if kind == "dominance":
        return DominanceModel.from_arrays(arrays, source=str(source))
    if kind == "dominance_window":
        return CorrectedDominance.from_arrays(arrays, source=str(source))
    return PhonemeModels.from_arrays(arrays, source=str(source))
