"""Phone labels of video frames: phoneme classes, segments and durations, utterances and the corpus split.
"""
import logging

import numpy as np

from talkmesh.core.errors import InputError

log = logging.getLogger("talkmesh")

SILENCE = "SIL"

PHONEME_CLASSES = {
    "bilabial": ("P", "B", "M"),
    "labiodental": ("F", "V"),
    "dental": ("TH", "DH"),
    "alveolar": ("T", "D", "N", "S", "Z", "L"),
    "postalveolar": ("SH", "ZH", "CH", "JH", "R"),
    "velar": ("K", "G", "NG", "HH"),
    "glide": ("W", "Y"),
    "rounded_vowel": ("UW", "UH", "OW", "AO", "OY", "AW", "ER"),
    "open_vowel": ("AA", "AE", "AH", "AY", "EH"),
    "spread_vowel": ("IY", "IH", "EY"),
    "silence": (SILENCE,),
}


PHONE_CLASS = {phone: name for name, phones in PHONEME_CLASSES.items() for phone in phones}


def normalized(label):
    """An ARPAbet label without its stress digit, upper case (``"aa1"`` -> ``"AA"``)."""
    return str(label).rstrip("012").upper()


def phone_class(phone):
    """The class of an ARPAbet phone (stress digits ignored); ``None`` for an unknown label."""
    return PHONE_CLASS.get(normalized(phone))






def seen_columns(labels, seen, counts, reported=None):
    """Each label's column among the phones a model has seen; a never-seen phone takes the most frequent seen
    phone of its class, then silence (then the most frequent), with a warning naming it once per ``reported`` set.

    Parameters
    ----------
    labels : (T,) str
    seen : list of str
        The model's phones, in column order.
    counts : (p,) int
        Training frames of each.
    reported : set, optional
        Phones already warned about (updated).

    Returns
    -------
    (T,) int64
    """
    reported = set() if reported is None else reported
    index = {phone: i for i, phone in enumerate(seen)}
    out = np.empty(len(labels), np.int64)
    for position, label in enumerate(labels):
        phone = normalized(label)
        if phone not in index:
            name = phone_class(phone)
            same = [i for i, known in enumerate(seen) if name is not None and phone_class(known) == name]
            index[phone] = (max(same, key=lambda i: counts[i]) if same
                            else seen.index(SILENCE) if SILENCE in seen else int(np.argmax(counts)))
            if phone not in reported:
                reported.add(phone)
                log.warning(f"phoneme {str(label)!r} was never seen in the corpus: using the model of "
                            f"{seen[index[phone]]}")
        out[position] = index[phone]
    return out


def training_set(parameters, labels, spans, model):
    """A speech model's training data, checked: the parameters and labels of every corpus frame, the frames of its
    training sentences and the phones seen there.

    Parameters
    ----------
    parameters : (T, d) float
    labels : (T,) str
    spans : list of (start, stop)
        The training sentences.
    model : str
        The model's name, for messages.

    Returns
    -------
    parameters : (T, d) float64
    labels : (T,) str
        Normalized (:func:`normalized`).
    train : (N,) int64
        The training frames.
    phones : (p,) str
        The phones of the training frames, sorted.
    counts : (p,) int64
        Their frames.
    """
    parameters = np.asarray(parameters, np.float64)
    labels = np.array([normalized(label) for label in labels])
    if len(parameters) != len(labels):
        raise ValueError(f"{len(parameters)} parameter rows for {len(labels)} labels")
    if not spans:
        raise InputError(model, "has no training sentences", "give the corpus more sentences")
    train = np.concatenate([np.arange(a, b) for a, b in spans])
    phones, counts = np.unique(labels[train], return_counts=True)
    return parameters, labels, train, phones, counts.astype(np.int64)


def require_frames(labels):
    """Refuse an utterance of no frames (every speech model's synthesis), with the fix."""
    if len(labels) == 0:
        raise InputError("utterance", "has zero length (no frames to animate)",
                         "give speech at least one video frame long (34 ms at 29.97 fps)")


def segments(labels):
    """Runs of one label in a per-frame label sequence.

    Parameters
    ----------
    labels : (T,) str

    Returns
    -------
    list of (label, start, stop)
        Half-open frame ranges in order, covering every frame.
    """
    labels = list(labels)
    runs, start = [], 0
    for index in range(1, len(labels) + 1):
        if index == len(labels) or labels[index] != labels[start]:
            runs.append((labels[start], start, index))
            start = index
    return runs


def durations(labels):
    """(T,) int64: the length in frames of the phone each frame belongs to."""
    out = np.zeros(len(labels), np.int64)
    for _, start, stop in segments(labels):
        out[start:stop] = stop - start
    return out


def background_frames(labels, frame_count, min_run=15):
    """Corpus frames to put a new mouth into: the longest silent stretch, played forward and back.

    In silence the corpus speaker's jaw and chin are still, so nothing outside the pasted mouth speaks;
    the eyes keep their natural blinks and motion.

    Parameters
    ----------
    labels : (Tc,) str
        The corpus's frame phones.
    frame_count : int

    Returns
    -------
    (frame_count,) int64
        Corpus frame indices.
    """
    runs = [(stop - start, start, stop) for label, start, stop in segments(np.asarray(labels))
            if label == SILENCE and stop - start >= min_run]
    _, start, stop = max(runs) if runs else (0, 0, len(labels))
    span = np.arange(start, stop)
    cycle = np.concatenate([span, span[-2:0:-1]]) if len(span) > 2 else span
    return cycle[np.arange(frame_count) % len(cycle)]


def take_spans(frame_count, clip_starts=None):
    """The takes of a corpus of ``frame_count`` frames whose takes start at ``clip_starts`` (default one take):
    list of half-open (start, stop) frame ranges, in order, covering the corpus."""
    starts = sorted({int(start) for start in (clip_starts if clip_starts is not None else [])} | {0})
    return list(zip(starts, [*starts[1:], int(frame_count)]))


def whole_runs(labels, start, stop, takes=None):
    """A sentence's frames widened to the whole of the phone runs it cuts, within its take: a corpus sentence is
    cut in the middle of a silence, an utterance is spoken from silence to silence.

    Parameters
    ----------
    labels : (T,) str
    start, stop : int
        The sentence, half-open.
    takes : list of (start, stop), optional
        The corpus's takes (:func:`take_spans`; default one).

    Returns
    -------
    (lo, hi) : int
    """
    first, last = next((a, b) for a, b in (takes or [(0, len(labels))]) if a <= start < b)
    lo, hi = start, stop
    while lo > first and labels[lo - 1] == labels[start]:
        lo -= 1
    while hi < last and labels[hi] == labels[stop - 1]:
        hi += 1
    return lo, hi


def utterance_ranges(labels, min_silence_frames=10, clip_starts=None):
    """Split a corpus's frame labels into utterances at silences of at least ``min_silence_frames``.

    Each utterance keeps half of the silence on either side (the mouth closing and opening). A corpus of many
    takes is also cut at every take's first frame (``clip_starts``), and each take split on its own, so no
    utterance spans two takes.

    Returns
    -------
    list of (start, stop)
        Half-open frame ranges covering the corpus, in order.
    """
    labels = np.asarray(labels)
    takes = take_spans(len(labels), clip_starts)
    if len(takes) > 1:
        return [(first + a, first + b) for first, last in takes
                for a, b in utterance_ranges(labels[first:last], min_silence_frames)]
    cuts = [0]
    for label, start, stop in segments(labels):
        if label == SILENCE and stop - start >= min_silence_frames and 0 < start and stop < len(labels):
            cuts.append((start + stop) // 2)
    cuts.append(len(labels))
    return [(a, b) for a, b in zip(cuts[:-1], cuts[1:]) if b > a]


def corpus_split(labels, clip_starts=None):
    """Split the corpus's sentences: of every five, three build the model, one tunes the trajectory
    settings and one is a test set nothing is fitted to (the first three go one to each).

    Returns
    -------
    masks : dict of str to (T,) bool
        ``train``, ``tune`` and ``test`` frame masks.
    sets : dict of str to list of (start, stop)
        The sentences' frame ranges in each set; with ``clip_starts`` (a corpus of many takes, see
        `utterance_ranges`) none spans two takes.
    """
    ranges = utterance_ranges(labels, clip_starts=clip_starts)
    sets = {"train": [], "tune": [], "test": []}
    roles = ("train", "tune", "test", "train", "train")  # any three sentences give each set one
    for number, span in enumerate(ranges):
        sets[roles[number % 5]].append(span)
    masks = {}
    for name, spans in sets.items():
        mask = np.zeros(len(labels), bool)
        for start, stop in spans:
            mask[start:stop] = True
        masks[name] = mask
    return masks, sets
