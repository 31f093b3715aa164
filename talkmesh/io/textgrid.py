"""Praat TextGrid files holding a word and phone alignment.

An alignment is two interval tiers named ``words`` and ``phones`` (phones in ARPAbet without stress
digits, as the CMU dictionary spells them). Conventions:

- Silence is an interval with an empty label in the file (the Praat and Montreal Forced Aligner
  convention). In memory, silence is simply where no segment is: :class:`Alignment` lists speech
  segments only, and :func:`frame_labels` reports ``"SIL"`` there. On read, the labels ``sil``,
  ``sp``, ``<sil>`` and ``spn`` (any case) that other aligners write are taken as silence too.
- Times are seconds from the start of the audio; a segment covers ``start_s <= t < end_s``.
- Reading accepts the long ("ooTextFile") and the short text format, UTF-8 or UTF-16 (Praat writes
  UTF-16 when a label is not ASCII). Writing produces the long format in UTF-8, atomically.
"""
import bisect
import dataclasses
import math
import re
from pathlib import Path

import numpy as np

from talkmesh.core.errors import InputError
from talkmesh.io.atomic import atomic_path
from talkmesh.io.records import write_text

SILENCE = "SIL"
"""The label :func:`frame_labels` gives to frames where no phone is spoken."""

_SILENCE_LABELS = {"", "sil", "sp", "<sil>", "spn", "silence"}

# Tolerance (s) for boundaries that disagree in the last digits, as written by other tools.
_TIME_TOLERANCE_S = 1e-6

_TOKEN = re.compile(r"""
    (?P<space>\s+)
  | (?P<string>"(?:[^"]|"")*")
  | (?P<flag><[A-Za-z]+>)
  | (?P<index>\[\s*\d*\s*\])
  | (?P<comment>![^\n]*)
  | (?P<name>[A-Za-z_][A-Za-z_]*\??)
  | (?P<number>[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)
  | (?P<punctuation>[=:])
""", re.VERBOSE)


@dataclasses.dataclass(frozen=True)
class Segment:
    """One labelled stretch of time.

    Attributes
    ----------
    start_s, end_s : float
        Start and end in seconds from the start of the audio, ``start_s <= end_s``.
    label : str
        A word (lowercase) or an ARPAbet phone without stress digit (``"AH"``).
    """

    start_s: float
    end_s: float
    label: str


@dataclasses.dataclass
class Alignment:
    """Word and phone timing of one utterance.

    Attributes
    ----------
    words : list of Segment
        Spoken words in time order, not overlapping; silence is not listed.
    phones : list of Segment
        Spoken phones in time order, not overlapping; silence is not listed.
    duration_s : float
        Length of the audio in seconds; every segment ends at or before it.
    """

    words: list
    phones: list
    duration_s: float


def frame_labels(alignment, fps, frame_count):
    """The phone spoken at each video frame.

    Frame ``i`` is sampled at its start time ``i / fps`` (frame 0 at time 0 of the audio, as the
    meshes are numbered).

    Parameters
    ----------
    alignment : Alignment
    fps : float
        Video frame rate, frames per second.
    frame_count : int
        Number of frames to label.

    Returns
    -------
    list of str
        ``frame_count`` ARPAbet phones, :data:`SILENCE` (``"SIL"``) where no phone is spoken.
    """
    if fps <= 0:
        raise ValueError(f"fps must be positive, got {fps}")
    starts = [phone.start_s for phone in alignment.phones]
    labels = []
    for frame in range(int(frame_count)):
        time_s = frame / fps
        index = bisect.bisect_right(starts, time_s) - 1
        if index >= 0 and time_s < alignment.phones[index].end_s:
            labels.append(alignment.phones[index].label)
        else:
            labels.append(SILENCE)
    return labels


def utterance_frame_count(duration_s, fps):
    """How many video frames animate an utterance of ``duration_s``: one per frame start inside the audio, the
    first at time 0 (so a 1 s utterance at 29.97 fps has 30)."""
    return int(duration_s * fps - 1e-9) + 1


def label_frames(alignment, fps, frame_count, textgrid_path, labels_path, labels=None, clips=None):
    """Write an alignment as a TextGrid and as one phone per video frame (TSV: frame, time_s, phone).

    ``labels`` (T,) gives the frame phones when they were found clip by clip; ``clips`` (T,) names each frame's
    clip, written as a fourth column ``clip`` (a corpus of many takes; see
    `talkmesh.corpus.digitize.read_clip_starts`).
    """
    labels = frame_labels(alignment, fps, frame_count) if labels is None else list(labels)
    write_textgrid(textgrid_path, alignment)
    if clips is None:
        rows = ["frame\ttime_s\tphone"] + [f"{i}\t{i / fps:.6f}\t{label}" for i, label in enumerate(labels)]
    else:
        rows = ["frame\ttime_s\tphone\tclip"] + [f"{i}\t{i / fps:.6f}\t{label}\t{clip}"
                                                 for i, (label, clip) in enumerate(zip(labels, clips))]
    write_text(labels_path, "\n".join(rows) + "\n")


def read_frame_labels(labels_path):
    """Phones per frame from the frame-phone TSV (``frame  time_s  phone ...``, one row per video frame, a header
    first) that :func:`label_frames` writes beside the TextGrid. (T,) array of str."""
    with open(labels_path, encoding="utf-8") as stream:
        next(stream)
        return np.array([line.rstrip("\n").split("\t")[2] for line in stream])


def read_frame_rate(labels_path):
    """Frames per second of a frame-phone TSV, from its first two rows' ``time_s``; None for one frame or none."""
    with open(labels_path, encoding="utf-8") as stream:
        next(stream)
        times = [float(line.split("\t")[1]) for line, _ in zip(stream, range(2))]
    return 1.0 / (times[1] - times[0]) if len(times) == 2 and times[1] > times[0] else None


def write_textgrid(path, alignment):
    """Write an alignment as a long-format Praat TextGrid (UTF-8), atomically.

    Gaps between segments, and before the first and after the last, become empty intervals, so each
    tier covers ``0 .. duration_s`` without holes, as Praat requires.

    Parameters
    ----------
    path : str or Path
    alignment : Alignment
    """
    duration_s = float(alignment.duration_s)
    tiers = [("words", _fill_gaps(alignment.words, duration_s)),
             ("phones", _fill_gaps(alignment.phones, duration_s))]
    lines = ['File type = "ooTextFile"', 'Object class = "TextGrid"', "",
             "xmin = 0", f"xmax = {duration_s!r}", "tiers? <exists>", f"size = {len(tiers)}", "item []:"]
    for tier_number, (name, intervals) in enumerate(tiers, start=1):
        lines += [f"    item [{tier_number}]:", '        class = "IntervalTier"',
                  f"        name = {_quote(name)}", "        xmin = 0", f"        xmax = {duration_s!r}",
                  f"        intervals: size = {len(intervals)}"]
        for interval_number, (start_s, end_s, label) in enumerate(intervals, start=1):
            lines += [f"        intervals [{interval_number}]:", f"            xmin = {start_s!r}",
                      f"            xmax = {end_s!r}", f"            text = {_quote(label)}"]
    with atomic_path(path) as temporary:
        temporary.write_text("\n".join(lines) + "\n", encoding="utf-8")


def read_textgrid(path):
    """Read the ``words`` and ``phones`` tiers of a Praat TextGrid (long or short text format).

    Tier names are matched without regard to case; other tiers are ignored.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    Alignment

    Raises
    ------
    InputError
        If the file cannot be read or decoded, is not a text TextGrid, is malformed (the message names
        the line), lacks a ``words`` or ``phones`` interval tier, or has intervals out of order,
        overlapping, or outside the grid's time range.
    """
    try:
        raw = open(path, "rb").read()
    except OSError as error:
        raise InputError(path, f"cannot be read ({error.strerror})",
                         "give the path of an existing Praat TextGrid") from error
    tokens = _Tokens(path, _decode(path, raw))
    file_type = tokens.string("the file type")
    object_class = tokens.string("the object class")
    if file_type not in ("ooTextFile", "ooTextFile short") or object_class != "TextGrid":
        raise InputError(path, f'is a Praat "{file_type}" file of class "{object_class}", not a text TextGrid',
                         "save it from Praat with Save as text file (or short text file)")
    grid_start_s = tokens.time("the grid start time")
    grid_end_s = tokens.time("the grid end time")
    if grid_end_s < grid_start_s:
        tokens.fail(f"the grid ends ({grid_end_s}) before it starts ({grid_start_s})")
    tier_count = tokens.count("the number of tiers") if tokens.flag("<exists>", "<absent>") else 0
    tiers = {}
    for _ in range(tier_count):
        tier_line = tokens.line()
        tier_class = tokens.string("the tier class")
        name = tokens.string("the tier name")
        tokens.time("the tier start time")
        tokens.time("the tier end time")
        if tier_class == "IntervalTier":
            intervals = []
            for _ in range(tokens.count("the number of intervals")):
                line = tokens.line()
                start_s = tokens.time("an interval start time")
                end_s = tokens.time("an interval end time")
                label = tokens.string("an interval label")
                intervals.append((line, start_s, end_s, label))
            tiers.setdefault(name.lower(), intervals)
        elif tier_class == "TextTier":
            for _ in range(tokens.count("the number of points")):
                tokens.time("a point time")
                tokens.string("a point label")
        else:
            raise InputError(path, f'line {tier_line}: unknown tier class "{tier_class}"',
                             'tiers must be "IntervalTier" or "TextTier"')
    segments = {}
    for tier_name in ("words", "phones"):
        if tier_name not in tiers:
            found = ", ".join(f'"{name}"' for name in tiers) or "none"
            raise InputError(path, f'has no interval tier named "{tier_name}" (interval tiers: {found})',
                             'name the word tier "words" and the phone tier "phones"')
        segments[tier_name] = _validate_tier(path, tier_name, tiers[tier_name], grid_start_s, grid_end_s)
    phones = [dataclasses.replace(phone, label=_strip_stress(phone.label)) for phone in segments["phones"]]
    return Alignment(words=segments["words"], phones=phones, duration_s=grid_end_s)


ALIGN_TICKS_PER_S = 25000
"""Time unit of GRID's ``.align`` files: 1/25,000 s (75,000 is the end of a 3 s clip)."""


def read_align(path, ticks_per_s=ALIGN_TICKS_PER_S):
    """Read a word-timing file in the GRID corpus's ``.align`` layout: one ``start end word`` line per word.

    Times are integers in ``1 / ticks_per_s`` s from the start of the clip; ``sil`` and ``sp`` (any of the
    silence labels a TextGrid may hold) are silence and are not listed.

    Parameters
    ----------
    path : str or Path
    ticks_per_s : int

    Returns
    -------
    Alignment
        ``words`` (lowercase) with their times in seconds, no ``phones`` (the file has none), ``duration_s``
        the end of the last line.

    Raises
    ------
    InputError
        If the file cannot be read, has a line that is not ``start end word`` with integer times, has
        intervals out of order or overlapping, or has no words.
    """
    try:
        text = _decode(path, Path(path).read_bytes())
    except OSError as error:
        raise InputError(path, f"cannot be read ({error.strerror})",
                         "give the path of an existing .align file (lines of: start end word)") from error
    words, previous_end, duration_s = [], 0, 0.0
    for number, line in enumerate(text.splitlines(), start=1):
        fields = line.split()
        if not fields:
            continue
        if len(fields) != 3 or not fields[0].isdigit() or not fields[1].isdigit():
            raise InputError(path, f"line {number} is {line.strip()!r}, not 'start end word' with integer times",
                             f"write one 'start end word' line per word, times in 1/{ticks_per_s} s")
        start, end = int(fields[0]), int(fields[1])
        if end < start or start < previous_end:
            raise InputError(path, f"line {number}: {start}..{end} ends before it starts or overlaps the line "
                                   f"before (which ends at {previous_end})", "list the words in time order")
        previous_end, duration_s = end, end / ticks_per_s
        if fields[2].lower() not in _SILENCE_LABELS:
            words.append(Segment(start / ticks_per_s, end / ticks_per_s, fields[2].lower()))
    if not words:
        raise InputError(path, "has no words", "give the word timing of the clip's speech")
    return Alignment(words=words, phones=[], duration_s=duration_s)


def _validate_tier(path, tier_name, intervals, grid_start_s, grid_end_s):
    """Check a tier's ``(line, start_s, end_s, label)`` intervals; return the non-silent ones as segments."""
    segments = []
    previous_end_s = grid_start_s
    for line, start_s, end_s, label in intervals:
        where = f'line {line}: tier "{tier_name}" interval {start_s}..{end_s}'
        if end_s < start_s:
            raise InputError(path, f"{where} ends before it starts", "give each interval xmin <= xmax")
        if start_s < previous_end_s - _TIME_TOLERANCE_S:
            raise InputError(path, f"{where} starts before the previous interval ends ({previous_end_s})",
                             "list intervals in time order without overlaps")
        if start_s < grid_start_s - _TIME_TOLERANCE_S or end_s > grid_end_s + _TIME_TOLERANCE_S:
            raise InputError(path, f"{where} lies outside the grid {grid_start_s}..{grid_end_s}",
                             "keep every interval inside the TextGrid's xmin..xmax")
        previous_end_s = end_s
        label = label.strip()
        if label.lower() not in _SILENCE_LABELS:
            segments.append(Segment(start_s, end_s, label))
    return segments


def _fill_gaps(segments, duration_s):
    """Tier intervals ``(start_s, end_s, label)`` covering ``0 .. duration_s``, gaps as empty labels."""
    intervals = []
    time_s = 0.0
    for segment in segments:
        if segment.start_s < time_s - _TIME_TOLERANCE_S or segment.end_s < segment.start_s:
            raise ValueError(f"segments must be in time order and not overlap, got {segment} after {time_s} s")
        if segment.start_s > time_s:
            intervals.append((time_s, segment.start_s, ""))
        intervals.append((max(segment.start_s, time_s), segment.end_s, segment.label))
        time_s = segment.end_s
    if duration_s < time_s - _TIME_TOLERANCE_S:
        raise ValueError(f"duration_s {duration_s} is shorter than the last segment end {time_s}")
    if duration_s > time_s or not intervals:
        intervals.append((time_s, max(duration_s, time_s), ""))
    return intervals


def _quote(text):
    return '"' + text.replace('"', '""') + '"'


def _strip_stress(phone):
    """``"AH0"`` -> ``"AH"``: the stress digits MFA and the CMU dictionary put on vowels."""
    return phone.rstrip("012") or phone


def _decode(path, raw):
    utf16 = raw.startswith((b"\xff\xfe", b"\xfe\xff"))
    try:
        return raw.decode("utf-16" if utf16 else "utf-8-sig")
    except UnicodeDecodeError as error:
        line = raw[:error.start].count(b"\n") + 1
        raise InputError(path, f"line {line}: is not valid {'UTF-16' if utf16 else 'UTF-8'} text",
                         "save the TextGrid as UTF-8 (Praat: Preferences > Text writing preferences)") from error


class _Tokens:
    """The strings, numbers and flags of a TextGrid in order; labels such as ``xmin =`` are skipped.

    Praat's own reader works the same way, which is why one parser reads both the long and the short
    format.
    """

    def __init__(self, path, text):
        self.path = path
        self.tokens = []
        line = 1
        position = 0
        while position < len(text):
            match = _TOKEN.match(text, position)
            if match is None:
                snippet = text[position:position + 20].split("\n")[0]
                raise InputError(path, f'line {line}: unexpected text "{snippet}"',
                                 "give a Praat TextGrid in text format (long or short)")
            kind = match.lastgroup
            if kind in ("string", "number", "flag"):
                self.tokens.append((kind, match.group(), line))
            line += match.group().count("\n")
            position = match.end()
        self.end_line = line
        self.next = 0

    def line(self):
        """Line number of the next token."""
        return self.tokens[self.next][2] if self.next < len(self.tokens) else self.end_line

    def fail(self, problem):
        raise InputError(self.path, f"line {self.line()}: {problem}",
                         "give a Praat TextGrid in text format (long or short)")

    def take(self, kind, what):
        if self.next >= len(self.tokens):
            self.fail(f"the file ends where {what} should be")
        token_kind, text, _ = self.tokens[self.next]
        if token_kind != kind:
            self.fail(f"expected {what}, found {text[:20]}")
        self.next += 1
        return text

    def string(self, what):
        return self.take("string", what)[1:-1].replace('""', '"')

    def time(self, what):
        value = float(self.take("number", what))
        if not math.isfinite(value):
            self.fail(f"{what} is not a finite number")
        return value

    def count(self, what):
        text = self.take("number", what)
        if not text.isdigit():
            self.fail(f"{what} is {text}, not a count")
        return int(text)

    def flag(self, present, absent):
        """Read ``<exists>``/``<absent>``: True if present."""
        text = self.take("flag", f"{present} or {absent}")
        if text not in (present, absent):
            self.fail(f"expected {present} or {absent}, found {text}")
        return text == present
