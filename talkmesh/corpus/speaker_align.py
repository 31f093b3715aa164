"""Forced alignment that learns the corpus's speaker: his phones' hidden Markov models, trained on takes whose
word timing is known, realign every new recording of his.

pocketsphinx's acoustic model (:mod:`talkmesh.corpus.align`) is trained on many American speakers. On a real
speaker (GRID s1) its word boundaries lie within 40 ms of the corpus's own timing for 84 % of them, and its
errors are his: a sentence's last word ends 12-32 ms early, words after the colour start 18 ms late. When the
corpus's takes come with their word timing (GRID ``.align`` files), this module learns from them how this man
sounds, phone by phone, and aligns his other recordings with that.

- **Features** (`acoustic_features`): :data:`CEPSTRA` cepstra of 26 log mel energies
  (`talkmesh.io.audio.log_mel_track`, 25 ms windows every 10 ms), their deltas and delta-deltas,
  each brought to mean 0 and spread 1 over the recording (its microphone and level taken away). Row ``k``
  is centred at ``k / 100`` s, and a boundary at row ``k`` is the time ``k / 100`` s.
- **Models** (`SpeakerModel`): every phone in its context (its left and right neighbours, silence included) has
  :data:`STATES` left-to-right states, each a mixture of :data:`MIXTURES` diagonal Gaussians and a chance of
  staying. A context seen for fewer than :data:`MIN_CONTEXT_FRAMES` frames in a state backs off to the phone,
  a phone never seen to a model of all speech (``*``). Silence has one model.
- **Training** (`train_speaker_model`): Viterbi training (segmental k-means). The phones of each take are
  those pocketsphinx chose (its pronunciation variants); each word's phones are aligned only inside the word's
  known span, and silence fills the time between words. Each phone starts evenly split into its states; then
  :data:`ITERATIONS` rounds of estimating the models from the frames each state holds, and realigning.
- **Realignment** (`realign`): a recording's pocketsphinx alignment gives its phones and pauses; the Viterbi
  path through the speaker's models gives their new times. A recording is cut in the middle of its pauses of
  :data:`PIECE_PAUSE_S` or more and each piece realigned on its own, so memory stays bounded.
- **Only for his voice.** Another voice realigned with his models comes out worse than pocketsphinx's (the
  studio's synthetic speaker with GRID s1's models: 50-78 % of word boundaries within 40 ms of the truth, against
  94-100 %), and no score here tells voices apart (mean log-likelihood per frame: his other takes -61 to -40,
  eleven other speakers -63 to -50). So the user says whose the utterances are (``align.corpus_speaker``).
- **Checked before it is used** (`talkmesh.stages.speaker_aligner.train_speaker_aligner`): a model trained on all
  but every 5th take must align those takes nearer their known timing than pocketsphinx, else the utterances keep
  pocketsphinx's alignment, with a warning (`SpeakerModel.helps`).

Measured on GRID s1 (his 100 takes at positions 3 and 4 modulo 5 by name: neither the preset's training nor its test
sentences): word boundaries within 40 ms of his ``.align`` timing, pocketsphinx 84.3 %; the model the preset trains
on its 98 training takes (3 states of 8 Gaussians) **95.9 %** (first word's start 76 %, last word's end 97 %, between
97.8 %; gains 2 or more on 46 takes, loses 2 or more on 3). Both his timing and this model's lie on 10 ms steps, and
37 of its 1,200 boundaries are exactly 40 ms off; until `talkmesh.corpus.align.boundary_errors_ms` rounded its
errors to a nanosecond, 29 of those counted as outside by their binary rounding, and every figure below was counted
so. Counted so, the preset's model: 93.5 % (mean error 26.5 -> 14.1 ms; first word's start 50
-> 73 %, last word's end 79 -> 94 %, between 88.3 -> 95.5 %; gains 2 or more on 41 takes, loses 2 or more on 7;
`benchmarks/speaker_align.py`; 93.4 %, 14.8 ms and 72 % before a recording's ends could take silence); on 49 takes,
3 Gaussians: 89.7 % (a sentence's first word's start 50 -> 64 %, its last word's end 79 -> 93 %, the boundaries
between 88 -> 92 %; per take, of 12 boundaries, it gains 2 or more on 32 takes and loses 2 or more on 14). The
choices, each measured on those takes with models trained from 49 training takes' own files (3 states of 3
Gaussians, in context: 91.4 %): 2 states 91.9 %, 4 states 88.9 %; 1 Gaussian 85.0 %, 2 89.6 %, 4 90.1 %; phones
without context 88.7 %; trained on pocketsphinx's own alignment instead of the known timing 81.1 %. On 98 takes with
8 Gaussians: 2 states 92.1 %; contexts from 12 frames 93.2 %, from 48 91.8 %; 8 rounds 93.4 %; 20 cepstra 93.1 %. Of
the boundaries it moves by 40-100 ms (49 takes, 3 Gaussians), 76 % end within 40 ms (41 % were). Tried since and
not kept, counted rounded, trained on the 100 training takes' own files (95.25 %): the silences before and after
speech with models of their own 95.25 %; a phone's frames after silence kept out of the phone's own model 95.75 %
(but trained on 50 takes, -0.3 and +0.2 points); 50 more takes with known timing (positions 3, validated on 4,
counted unrounded: 92.8 against 93.2 %). The sentence's first word is what is left: where it fails, his ``.align``
often makes "set" or "lay" 460-600 ms long (their median 335 and 375 ms), the word's sound starting later than its
timing says (srah5s: "set" from 0.16 s, its /s/ from 0.55 s, where this model starts it).
"""
import bisect
import dataclasses
import functools

import numpy as np
from scipy.fft import dct

from talkmesh.core.errors import InputError
from talkmesh.core.progress import log
from talkmesh.io.audio import TRACK_RATE, log_mel_track, read_audio
from talkmesh.io.records import read_npz, write_npz
from talkmesh.io.textgrid import Alignment, Segment

FRAMES_PER_S = TRACK_RATE
"""Feature rows per second: the log mel track's."""

CEPSTRA = 13
"""Cepstra per row, energy (c0) included."""

STATES = 3
"""Left-to-right states of every phone and of silence."""

MIXTURES = 8
"""Gaussians per state (fewer where a state has fewer than 30 frames per Gaussian). On GRID s1's 100 validation
takes, trained on 98 takes: 3 Gaussians 90.7 %, 4 92.2 %, 6 92.4 %, 8 93.4 %, 12 93.1 %, 16 93.2 %; on 49 takes: 3
89.7 %, 6 91.0 %, 8 90.6 %."""

MIN_CONTEXT_FRAMES = 24
"""Frames a phone-in-context's state needs to have a model of its own, else it backs off to the phone."""

ITERATIONS = 5
"""Rounds of Viterbi training."""

PIECE_PAUSE_S = 0.2
"""A recording is realigned piece by piece, cut in the middle of pauses at least this long."""

SILENCE = "SIL"
SPEECH = "*"
_FRAMES_PER_GAUSSIAN = 30
_VARIANCE_FLOOR = 0.01  # of the features' variance over all training frames
_GMM_ROUNDS = 8


def acoustic_features(samples, sample_rate=16000):
    """Cepstra with deltas of mono speech (samples (n,) float in [-1, 1]), each feature at mean 0 and spread 1 over
    the recording: (N, 3 * CEPSTRA) float64, row ``k`` from the 25 ms window centred at ``k / 100`` s."""
    cepstra = dct(log_mel_track(samples, sample_rate, bands=26), type=2, norm="ortho", axis=1)[:, :CEPSTRA]
    deltas = np.gradient(cepstra, axis=0)
    features = np.hstack([cepstra, deltas, np.gradient(deltas, axis=0)])
    return (features - features.mean(axis=0)) / (features.std(axis=0) + 1e-6)


@dataclasses.dataclass
class Unit:
    """One phone (or silence) of a recording, in feature rows: ``start`` to ``stop`` (exclusive)."""

    phone: str
    word: int  # index of its word in the alignment's words; -1 for silence
    start: int
    stop: int


@dataclasses.dataclass
class SpeakerModel:
    """The HMM states of one speaker's phones.

    Attributes
    ----------
    names : list of str
        ``s`` state names, ``"<model>/<state>"``: ``"SIL/0"``, ``"B-IH+N/1"`` (phone in context), ``"IH/1"``
        (the phone), ``"*/2"`` (any speech).
    weights : (s, m) float64
        Mixture weights per state (0 for a state's unused components).
    means, variances : (s, m, d) float64
    stay : (s,) float64
        Chance of staying in the state from one row to the next.
    validation : (2,) float64
        Word boundaries within 40 ms of the known timing on validation takes (never trained on): pocketsphinx's,
        then realigned by a model trained on the other takes; NaN when there were too few takes to validate.
    """

    names: list
    weights: np.ndarray
    means: np.ndarray
    variances: np.ndarray
    stay: np.ndarray
    validation: np.ndarray = dataclasses.field(default_factory=lambda: np.full(2, np.nan))

    def helps(self):
        """Whether realigning beat pocketsphinx on the validation takes."""
        return bool(self.validation[1] > self.validation[0])

    def validation_metrics(self):
        """``validation`` for results/metrics: ``speaker_aligner_validation_within_40ms`` and pocketsphinx's
        ``..._pocketsphinx_within_40ms`` (None without validation takes)."""
        before, after = (None if np.isnan(value) else float(value) for value in self.validation)
        return {"speaker_aligner_validation_pocketsphinx_within_40ms": before,
                "speaker_aligner_validation_within_40ms": after}

    def to_arrays(self):
        return {"names": np.array(self.names), "weights": self.weights, "means": self.means,
                "variances": self.variances, "stay": self.stay, "validation": self.validation}

    @classmethod
    def from_arrays(cls, arrays, source="the speaker model"):
        try:
            model = cls(names=[str(name) for name in arrays["names"]], weights=np.asarray(arrays["weights"], float),
                        means=np.asarray(arrays["means"], float), variances=np.asarray(arrays["variances"], float),
                        stay=np.asarray(arrays["stay"], float), validation=np.asarray(arrays["validation"], float))
        except KeyError as error:
            raise InputError(source, f"has no array {error.args[0]!r}: it is not a speaker model",
                             "train the speaker model again (rule speaker_aligner)", stale=source) from None
        states = len(model.names)
        if (model.weights.shape[0] != states or model.means.shape[:2] != model.weights.shape
                or model.variances.shape != model.means.shape or model.stay.shape != (states,)):
            raise InputError(source, f"holds arrays of mismatched shapes ({states} states, weights "
                                     f"{model.weights.shape}, means {model.means.shape})",
                             "train the speaker model again (rule speaker_aligner)", stale=source)
        return model

    def rows(self, unit_names):
        """Model rows of each state of units named ``unit_names`` (phones in context or ``SIL``), backed off.

        Returns
        -------
        (STATES * len(unit_names),) int64
        """
        rows = []
        for name in unit_names:
            for state in range(STATES):
                for candidate in (name, _phone_of(name), SPEECH):
                    if f"{candidate}/{state}" in self._row_of:
                        rows.append(self._row_of[f"{candidate}/{state}"])
                        break
        return np.array(rows, np.int64)

    @functools.cached_property
    def _row_of(self):
        return {name: row for row, name in enumerate(self.names)}

    def log_likelihoods(self, features, rows):
        """(T, len(rows)) float64: log density of each feature row under each of the given states."""
        out = np.empty((len(features), len(rows)))
        cache = {}
        for column, row in enumerate(rows):
            if row not in cache:
                cache[row] = _mixture_log_density(features, self.weights[row], self.means[row], self.variances[row])
            out[:, column] = cache[row]
        return out


def unit_names(units):
    """The model name of each unit: ``SIL``, or ``left-phone+right`` with its neighbours (silence at the ends)."""
    names = []
    for index, unit in enumerate(units):
        if unit.phone == SILENCE:
            names.append(SILENCE)
            continue
        left = units[index - 1].phone if index > 0 else SILENCE
        right = units[index + 1].phone if index + 1 < len(units) else SILENCE
        names.append(f"{left}-{unit.phone}+{right}")
    return names


def alignment_units(alignment, frame_count):
    """A recording's phones and the silences between them, in feature rows.

    Parameters
    ----------
    alignment : Alignment
        Words and phones (silence not listed), as `talkmesh.corpus.align.align` gives them.
    frame_count : int
        Feature rows of the recording.

    Returns
    -------
    list of Unit
        Covering rows ``0 .. frame_count`` without gaps; each phone names the word whose span holds its middle.
    """
    units, position = [], 0
    word_starts = [segment.start_s for segment in alignment.words]
    for phone in alignment.phones:
        start = min(_row(phone.start_s), frame_count)
        stop = min(max(_row(phone.end_s), start), frame_count)
        if stop <= start:
            continue
        if start > position:
            units.append(Unit(SILENCE, -1, position, start))
        middle = 0.5 * (phone.start_s + phone.end_s)
        word = bisect.bisect_right(word_starts, middle) - 1  # the last word starting before the middle, if it holds it
        if word < 0 or middle > alignment.words[word].end_s:
            word = -1
        units.append(Unit(phone.label, word, max(start, position), stop))
        position = stop
    if position < frame_count:
        units.append(Unit(SILENCE, -1, position, frame_count))
    return [unit for unit in units if unit.stop > unit.start]


def known_units(alignment, known, frame_count):
    """Units of a training take with its words at their known times: each word's phones (from ``alignment``,
    spread over the known span in proportion to their aligned lengths), silence between words.

    Parameters
    ----------
    alignment : Alignment
        The take's pocketsphinx alignment (its phones' sequence and pronunciation).
    known : Alignment
        The take's known word timing, the same words.
    frame_count : int

    Returns
    -------
    list of Unit or None
        None when the word sequences differ or a known word is shorter than one row per phone.
    """
    if [word.label for word in alignment.words] != [word.label for word in known.words]:
        return None
    phones_of = {}
    for unit in alignment_units(alignment, frame_count):
        phones_of.setdefault(unit.word, []).append(unit)
    units, position = [], 0
    for index, word in enumerate(known.words):
        phones = phones_of.get(index, [])
        start, stop = min(_row(word.start_s), frame_count), min(_row(word.end_s), frame_count)
        if not phones or stop - start < len(phones) or start < position:
            return None
        if start > position:
            units.append(Unit(SILENCE, -1, position, start))
        lengths = np.array([unit.stop - unit.start for unit in phones], float)
        edges = start + np.round(np.cumsum(np.concatenate([[0.0], lengths])) / lengths.sum() * (stop - start))
        units += [Unit(unit.phone, index, int(edges[k]), int(edges[k + 1])) for k, unit in enumerate(phones)]
        position = stop
    if position < frame_count:
        units.append(Unit(SILENCE, -1, position, frame_count))
    return units


def train_speaker_model(takes, iterations=ITERATIONS):
    """Viterbi-train a speaker's phone HMMs on takes with known word timing.

    Parameters
    ----------
    takes : list of (features, units)
        Per take, its `acoustic_features` ``(T, d)`` and its `known_units`.
    iterations : int

    Returns
    -------
    SpeakerModel
    """
    if not takes:
        raise ValueError("no takes to train a speaker model on")
    variance = np.vstack([features for features, _ in takes]).var(axis=0)
    paths = [_even_path(units) for _, units in takes]
    model = None
    for _ in range(iterations):
        model = _estimate(takes, paths, variance)
        paths = [_constrained_path(model, features, units) for features, units in takes]
    return _estimate(takes, paths, variance)


def realign(model, features, alignment):
    """New times for an alignment's words and phones, from the speaker's models.

    Parameters
    ----------
    model : SpeakerModel
    features : (T, d) float64
        The recording's `acoustic_features`.
    alignment : Alignment
        Its pocketsphinx alignment; the phones, their order and the pauses between them stay.

    Returns
    -------
    Alignment
        The same words and phones at their new times (a piece with fewer rows than states keeps its times).
    """
    units = alignment_units(alignment, len(features))
    # pocketsphinx may start the first word at the recording's first row, or end the last at its end (GRID s1's
    # "place" put at 0 s, 0.55 s early, in noise before he speaks): his silence model may still take those rows
    if units and units[0].phone != SILENCE:
        units.insert(0, Unit(SILENCE, -1, 0, 0))
    if units and units[-1].phone != SILENCE:
        units.append(Unit(SILENCE, -1, len(features), len(features)))
    new_units = []
    for piece in _pieces(units):
        path = _span_path(model, features, piece[0].start, piece[-1].stop, unit_names(piece))
        new_units += _units_of_path(piece, path) if path is not None else piece
    phones = [Segment(unit.start / FRAMES_PER_S, unit.stop / FRAMES_PER_S, unit.phone)
              for unit in new_units if unit.phone != SILENCE]
    spans = _word_spans(new_units)
    words = [Segment(spans[index][0] / FRAMES_PER_S, spans[index][1] / FRAMES_PER_S, word.label)
             if index in spans else word for index, word in enumerate(alignment.words)]
    return Alignment(words=_ending_by(words, alignment.duration_s), phones=_ending_by(phones, alignment.duration_s),
                     duration_s=alignment.duration_s)


def write_speaker_model(path, model):
    write_npz(path, model.to_arrays())


def read_speaker_model(path):
    """The `SpeakerModel` written by `write_speaker_model`; a bad file raises InputError naming it."""
    return SpeakerModel.from_arrays(read_npz(path, "train the speaker model again (rule speaker_aligner)"),
                                    source=path)


def realign_recording(model_path, audio_path, alignment):
    """`realign` a recording's pocketsphinx alignment with the speaker model in ``model_path``; pocketsphinx's
    alignment stays, with a warning, when the model did not beat it on its validation takes."""
    model = read_speaker_model(model_path)
    if not model.helps():
        log.warning(f"{audio_path}: keeping pocketsphinx's alignment; the corpus speaker's phone models "
                    f"({model_path}) did not align his validation takes better (within 40 ms: "
                    f"{model.validation[1]:.1%} against {model.validation[0]:.1%}; more takes with known word "
                    f"timing would help)")
        return alignment
    samples, sample_rate = read_audio(audio_path)
    return realign(model, acoustic_features(samples, sample_rate), alignment)


# ---------------------------------------------------------------------------------------------------------


def _row(seconds):
    return int(round(seconds * FRAMES_PER_S))


def _word_spans(units):
    """{word index: (first row, row past the end)} of the units' words."""
    spans = {}
    for unit in units:
        if unit.word >= 0:
            spans[unit.word] = (spans.get(unit.word, (unit.start,))[0], unit.stop)
    return spans


def _ending_by(segments, end_s):
    return [dataclasses.replace(segment, end_s=min(segment.end_s, end_s)) for segment in segments]


def _phone_of(name):
    return name.split("-", 1)[1].split("+", 1)[0] if "-" in name else name


def _component_log_densities(features, weights, means, variances):
    """(T, m) log of each weighted diagonal Gaussian's density at each row. features (T, d); weights (m,); means,
    variances (m, d)."""
    squared = (((features[:, None, :] - means[None]) ** 2) / variances[None]).sum(axis=2)
    return np.log(weights)[None] - 0.5 * (squared + np.log(2 * np.pi * variances).sum(axis=1)[None])


def _mixture_log_density(features, weights, means, variances):
    """(T,) log density of rows under a diagonal Gaussian mixture; components of weight 0 are left out."""
    used = weights > 0
    log_components = _component_log_densities(features, weights[used], means[used], variances[used])
    peak = log_components.max(axis=1)
    return peak + np.log(np.exp(log_components - peak[:, None]).sum(axis=1))


def _fit_mixture(frames, components, variance_floor):
    """Weights (m,), means (m, d), variances (m, d) of a diagonal Gaussian mixture fitted to ``frames`` (n, d):
    one Gaussian, then each split in two along its spread and refitted by EM, until there are ``components``
    (fewer where there are under 30 frames per Gaussian: the trailing weights are then 0)."""
    used = max(1, min(components, len(frames) // _FRAMES_PER_GAUSSIAN))
    weights = np.ones(1)
    means = frames.mean(axis=0)[None]
    variances = np.maximum(frames.var(axis=0), variance_floor)[None]
    while len(weights) < used:
        count = min(len(weights), used - len(weights))  # the heaviest ``count`` components split
        split = np.argsort(-weights, kind="stable")[:count]
        offset = 0.2 * np.sqrt(variances[split])
        means = np.vstack([np.delete(means, split, axis=0), means[split] - offset, means[split] + offset])
        variances = np.vstack([np.delete(variances, split, axis=0), variances[split], variances[split]])
        weights = np.concatenate([np.delete(weights, split), weights[split] / 2, weights[split] / 2])
        for _ in range(_GMM_ROUNDS):
            log_components = _component_log_densities(frames, weights, means, variances)
            responsibility = np.exp(log_components - log_components.max(axis=1, keepdims=True))
            responsibility /= responsibility.sum(axis=1, keepdims=True)
            counts = responsibility.sum(axis=0) + 1e-6
            weights = counts / counts.sum()
            means = responsibility.T @ frames / counts[:, None]
            variances = np.maximum(responsibility.T @ frames ** 2 / counts[:, None] - means ** 2, variance_floor)
    pad = components - used
    return (np.concatenate([weights, np.zeros(pad)]), np.vstack([means, np.repeat(means[:1], pad, axis=0)]),
            np.vstack([variances, np.repeat(variances[:1], pad, axis=0)]))


def _estimate(takes, paths, variance):
    """The models from the rows each state holds on the takes' paths (state index per row)."""
    frames, visits = {}, {}
    for (features, units), path in zip(takes, paths):
        names = unit_names(units)
        edges = _state_edges(path, STATES * len(units))
        for column in range(STATES * len(units)):
            held = features[edges[column]:edges[column + 1]]
            if not len(held):
                continue
            name, state = names[column // STATES], column % STATES
            keys = {f"{name}/{state}"}
            if name != SILENCE:
                keys |= {f"{_phone_of(name)}/{state}", f"{SPEECH}/{state}"}
            for key in keys:
                frames.setdefault(key, []).append(held)
                visits[key] = visits.get(key, 0) + 1
    names, mixtures, stay = [], [], []
    for key in sorted(frames):
        held = np.vstack(frames[key])
        if "-" in key and len(held) < MIN_CONTEXT_FRAMES:
            continue
        names.append(key)
        mixtures.append(_fit_mixture(held, MIXTURES, _VARIANCE_FLOOR * variance))
        stay.append(1.0 - visits[key] / max(len(held), visits[key] + 1))
    weights, means, variances = (np.stack(part) for part in zip(*mixtures))
    return SpeakerModel(names=names, weights=weights, means=means, variances=variances,
                        stay=np.clip(np.array(stay), 0.05, 0.95))


def _even_path(units):
    """State index per row with every unit's rows split evenly over its states."""
    path = np.empty(units[-1].stop, np.int64)
    for index, unit in enumerate(units):
        rows = np.arange(unit.stop - unit.start)
        if not len(rows):
            continue
        path[unit.start:unit.stop] = STATES * index + np.minimum(rows * STATES // len(rows), STATES - 1)
    return path


def _viterbi(loglik, stay):
    """Best left-to-right path through states ``0 .. n - 1`` (each entered once, in order), from state 0 at row 0
    to state ``n - 1`` at the last row. loglik (T, n), stay (n,); returns (T,) int64 state per row."""
    rows, states = loglik.shape
    log_stay, log_move = np.log(stay), np.log1p(-stay)
    score = np.full(states, -np.inf)
    score[0] = loglik[0, 0]
    moved = np.zeros((rows, states), bool)
    for row in range(1, rows):
        staying = score + log_stay
        moving = np.concatenate([[-np.inf], score[:-1] + log_move[:-1]])
        moved[row] = moving > staying
        score = np.maximum(staying, moving) + loglik[row]
    path = np.empty(rows, np.int64)
    state = states - 1
    for row in range(rows - 1, -1, -1):
        path[row] = state
        state -= moved[row, state]
    return path


def _span_path(model, features, start, stop, names):
    """Viterbi path (state index per row, from ``start``) through the states of units named ``names`` over
    feature rows ``start:stop``; None when there are fewer rows than states."""
    rows = model.rows(names)
    if stop - start < len(rows):
        return None
    return _viterbi(model.log_likelihoods(features[start:stop], rows), model.stay[rows])


def _constrained_path(model, features, units):
    """A training take's path with each word's phones inside the word's known span, each silence alone."""
    path = np.empty(units[-1].stop, np.int64)
    groups, names = [], unit_names(units)
    for index, unit in enumerate(units):
        if groups and unit.word >= 0 and units[groups[-1][-1]].word == unit.word:
            groups[-1].append(index)
        else:
            groups.append([index])
    for group in groups:
        start, stop = units[group[0]].start, units[group[-1]].stop
        local = _span_path(model, features, start, stop, [names[index] for index in group])
        if local is None:
            local = _even_path([dataclasses.replace(units[index], start=units[index].start - start,
                                                    stop=units[index].stop - start) for index in group])
        path[start:stop] = STATES * group[0] + local
    return path


def _pieces(units):
    """The units cut in the middle of every silence of at least PIECE_PAUSE_S (the halves in both pieces)."""
    shortest = round(PIECE_PAUSE_S * FRAMES_PER_S)
    pieces, current = [], []
    for index, unit in enumerate(units):
        inside = 0 < index < len(units) - 1
        if unit.phone == SILENCE and inside and unit.stop - unit.start >= shortest:
            middle = (unit.start + unit.stop) // 2
            current.append(dataclasses.replace(unit, stop=middle))
            pieces.append(current)
            current = [dataclasses.replace(unit, start=middle)]
        else:
            current.append(unit)
    pieces.append(current)
    return pieces


def _units_of_path(units, path):
    """The units with the rows the path gives their states."""
    edges = units[0].start + _state_edges(path // STATES, len(units))
    return [dataclasses.replace(unit, start=int(edges[index]), stop=int(edges[index + 1]))
            for index, unit in enumerate(units)]


def _state_edges(path, states):
    """(states + 1,) int64: where each state's rows begin on a path that never goes back (state index per row),
    and its end."""
    return np.searchsorted(path, np.arange(states + 1), side="left")
