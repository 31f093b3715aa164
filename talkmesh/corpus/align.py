"""Forced alignment of speech to its words and phones with pocketsphinx.

:func:`align` returns when each word and each ARPAbet phone of an utterance is spoken. It uses the
acoustic model and pronunciation dictionary bundled with pocketsphinx 5 (US English) in two passes:
words against the audio (a finite-state grammar of the transcript, optional silence between words),
then phones and states inside those words (``set_alignment``). The settings that make it reliable
(``bestpath=False``, beams of 1e-80) come from ``reference/stack-notes.md`` section 6.

- Words missing from the dictionary get a pronunciation from espeak-ng (:mod:`talkmesh.corpus.espeak`).
- Recordings longer than :data:`MAX_PIECE_S` are cut at pauses found by the word pass, and each piece is
  aligned on its own, so the phone pass stays small in memory and time; times are stitched back.
- Without a transcript, the words are first recognized with pocketsphinx's language model; that is
  less accurate, and a warning says so.
- An existing TextGrid is read and checked against the audio instead of aligning.

Every problem a user can cause raises :class:`talkmesh.core.errors.InputError`.
"""
import dataclasses
import re
from pathlib import Path

import numpy as np

from talkmesh.core.errors import InputError
from talkmesh.core.progress import log
from talkmesh.io.textgrid import Alignment, Segment, read_textgrid

SAMPLE_RATE = 16000
"""Audio sample rate (Hz) of the bundled acoustic model."""

FRAMES_PER_S = 100
"""pocketsphinx analysis frames per second (10 ms hop)."""

MAX_PIECE_S = 20.0
"""Longest stretch of audio aligned in one phone pass; longer recordings are cut at pauses."""

MIN_PAUSE_S = 0.15
"""Shortest silence between words at which a long recording may be cut."""

FRAME_OFFSET_S = 0.0128 - 0.005
"""Time of a boundary after its frame's start: frame ``t`` analyses 10 t .. 10 t + 25.6 ms, so the
boundary between frames ``t - 1`` and ``t`` lies midway between their window centres, 10 t + 7.8 ms.
(Measured against espeak-ng timing, uncorrected frame starts are 10-12 ms early.)"""

BEAM = 1e-80
"""Beam width of both passes; the defaults (1e-48) lose the grammar's final state on long sentences."""

RECOGNIZER = {"fwdflat": False, "maxhmmpf": 2000}
"""Recognizer settings beyond pocketsphinx's defaults: no second (flat-lexicon) pass, at most 2000 HMMs searched
per frame. On the 14 clips of TALKMESH_DATA/speech (139 words) they take 2.3 times less CPU time (5.9 s, not
13.8 s; the 11.7 s LibriSpeech clip 1.3 s, not 2.8 s) at a word error rate of 0.25 (the defaults: 0.29)."""

PHONES = frozenset(
    "AA AE AH AO AW AY B CH D DH EH ER EY F G HH IH IY JH K L M N NG OW OY P R S SH T TH UH UW V W Y Z ZH".split())
"""The ARPAbet phones of the acoustic model (silence aside), without stress digits."""

# Noise floor added to the audio (int16 units, fixed seed so results are reproducible). Exact digital
# silence between sentences makes pocketsphinx lose the grammar's final state on long files, and
# synthetic speech (espeak-ng) renders stop closures as digital silence, unlike any recording the
# acoustic model was trained on: with a 2-LSB floor it gives a closure to the neighbouring phone
# ("at the": the T's closure went to DH, 60-70 ms early). 32 LSB (-60 dBFS, a quiet room) is below
# the noise of real recordings. On the demo's 40 corpus sentences (espeak wav) it raised word boundaries
# within 40 ms from 94.0 % to 96.2 % (8 LSB: 94.9 %, 16: 95.3 %, 64: 96.4 %); 95.9 % through the
# corpus video's audio.
_DITHER_LSB = 32.0
_DITHER_SEED = 0
_ERROR_DECIMALS = 6  # of a millisecond

_WORD = re.compile(r"[^\W_]+(?:'[^\W_]+)*")
_APOSTROPHES = str.maketrans({"\u2019": "'", "\u2018": "'", "\u02bc": "'", "`": "'"})
_ALTERNATE = re.compile(r"\(\d+\)$")


@dataclasses.dataclass
class BoundaryErrors:
    """Absolute timing errors of matched boundaries between an estimated and a true alignment.

    Attributes
    ----------
    words_ms : (2 * w,) float64
        Start and end error of each matched word, milliseconds.
    phones_ms : (2 * p,) float64
        Start and end error of each matched phone, milliseconds.
    """

    words_ms: np.ndarray
    phones_ms: np.ndarray

    def metrics(self, tolerance_ms=40.0):
        """Flat summary for ``results/metrics/align.json``.

        Parameters
        ----------
        tolerance_ms : float
            Word boundaries at most this far off count as correct.

        Returns
        -------
        dict of str to float
            ``word_boundaries_within_40ms`` (fraction, named after ``tolerance_ms``),
            ``word_boundary_error_median_ms``, ``phone_boundary_error_median_ms``,
            ``word_boundaries``, ``phone_boundaries`` (counts). Medians are NaN without boundaries.
        """
        def median(values):
            return float(np.median(values)) if len(values) else float("nan")

        within = float(np.mean(self.words_ms <= tolerance_ms)) if len(self.words_ms) else float("nan")
        return {f"word_boundaries_within_{tolerance_ms:g}ms": within,
                "word_boundary_error_median_ms": median(self.words_ms),
                "phone_boundary_error_median_ms": median(self.phones_ms),
                "word_boundaries": float(len(self.words_ms)),
                "phone_boundaries": float(len(self.phones_ms))}


def align(audio_path, transcript=None, textgrid=None):
    """Word and phone timing of a recording of speech.

    Parameters
    ----------
    audio_path : str or Path
        Speech in any format, rate and channel count :func:`talkmesh.io.audio.read_audio` reads.
    transcript : str or Path, optional
        The words spoken: the text itself (a ``str``), or a UTF-8 text file (a ``Path``). Case,
        punctuation and line breaks do not matter (see :func:`normalize_transcript`). Without it the
        words are recognized first, with lower accuracy.
    textgrid : str or Path, optional
        An existing alignment (Praat TextGrid with ``words`` and ``phones`` tiers) to use instead of
        aligning; it is checked against the audio.

    Returns
    -------
    Alignment
        Words (normalized, lowercase) and ARPAbet phones; ``duration_s`` is the audio's length (a
        given TextGrid's own, once checked to match the audio's).

    Raises
    ------
    InputError
        Unreadable or silent audio, an empty or non-UTF-8 transcript, a word no pronunciation can be
        found for, speech that cannot be aligned to the transcript, or a TextGrid that is malformed or
        does not fit the audio.
    """
    from talkmesh.io.audio import read_audio

    if transcript is not None and textgrid is not None:
        raise ValueError("give a transcript or a textgrid, not both")
    samples, _ = read_audio(audio_path, sample_rate=SAMPLE_RATE)
    duration_s = len(samples) / SAMPLE_RATE
    if textgrid is not None:
        return _check_textgrid(textgrid, duration_s)
    pcm = _to_pcm(samples)
    if transcript is None:
        log.warning(f"{audio_path}: no transcript given; recognizing the words first, so the alignment is "
                    "less accurate than with a transcript")
        words = _recognize(audio_path, pcm)
    else:
        words = _transcript_words(transcript)
    decoder = _decoder("align")
    _add_missing_words(decoder, words, transcript if isinstance(transcript, Path) else "the transcript")
    word_frames = _align_words(decoder, pcm, words, audio_path)
    pieces = _cut_at_pauses(word_frames, pcm, round(MAX_PIECE_S * FRAMES_PER_S))
    word_segments, phone_segments = [], []
    for piece_number, (start_frame, end_frame, piece_words) in enumerate(pieces):
        piece_pcm = pcm[start_frame * SAMPLE_RATE // FRAMES_PER_S:end_frame * SAMPLE_RATE // FRAMES_PER_S]
        if len(pieces) > 1:
            log.info(f"{audio_path}: aligning piece {piece_number + 1}/{len(pieces)} "
                     f"({start_frame / FRAMES_PER_S:.1f}-{end_frame / FRAMES_PER_S:.1f} s)")
            _align_words(decoder, piece_pcm, piece_words, audio_path)
        piece_word_segments, piece_phone_segments = _align_phones(decoder, piece_pcm, audio_path,
                                                                  start_frame / FRAMES_PER_S)
        word_segments += piece_word_segments
        phone_segments += piece_phone_segments
    return Alignment(words=_clip(word_segments, duration_s), phones=_clip(phone_segments, duration_s),
                     duration_s=duration_s)


def normalize_transcript(text):
    """The words of a transcript as the dictionary spells them.

    Lowercase; punctuation and line breaks are dropped; hyphens split words; apostrophes inside a word
    are kept (``"Don't"`` -> ``"don't"``, typographic apostrophes too). Digits stay as written
    (``"13"``); espeak-ng gives them a pronunciation.

    Parameters
    ----------
    text : str

    Returns
    -------
    list of str
    """
    return _WORD.findall(text.translate(_APOSTROPHES).lower())


def boundary_errors_ms(estimated, truth):
    """Absolute errors of word and phone boundaries of an alignment against known timing.

    Words and phones are paired by an edit-distance alignment of the two label sequences and only pairs
    with equal labels count (so with identical word sequences, words pair by index). Each pair gives a
    start and an end error, rounded to a nanosecond: boundaries that lie on the same 10 ms steps (GRID's
    timing, a 100-rows-a-second aligner) are then exactly 0, 10, 20 ... ms apart, and one 40 ms off is within
    40 ms whatever its binary rounding (``abs(0.75 - 0.71) * 1000`` is 40.000000000000036).

    Parameters
    ----------
    estimated, truth : Alignment

    Returns
    -------
    BoundaryErrors
    """
    def errors(estimated_segments, true_segments, normalize):
        pairs = _matched_pairs([normalize(segment.label) for segment in estimated_segments],
                               [normalize(segment.label) for segment in true_segments])
        errors_ms = [abs(getattr(estimated_segments[i], end) - getattr(true_segments[j], end)) * 1000.0
                     for i, j in pairs for end in ("start_s", "end_s")]
        return np.round(np.array(errors_ms, dtype=np.float64), _ERROR_DECIMALS)

    return BoundaryErrors(words_ms=errors(estimated.words, truth.words, str.lower),
                          phones_ms=errors(estimated.phones, truth.phones, lambda label: label.upper()))


def _matched_pairs(first, second):
    """Index pairs ``(i, j)`` with ``first[i] == second[j]`` on a minimum edit-distance alignment."""
    rows, columns = len(first), len(second)
    cost = np.zeros((rows + 1, columns + 1), dtype=np.int64)
    cost[:, 0] = np.arange(rows + 1)
    cost[0, :] = np.arange(columns + 1)
    for i in range(1, rows + 1):
        for j in range(1, columns + 1):
            cost[i, j] = min(cost[i - 1, j] + 1, cost[i, j - 1] + 1,
                             cost[i - 1, j - 1] + (first[i - 1] != second[j - 1]))
    pairs = []
    i, j = rows, columns
    while i > 0 and j > 0:
        if cost[i, j] == cost[i - 1, j - 1] + (first[i - 1] != second[j - 1]):
            if first[i - 1] == second[j - 1]:
                pairs.append((i - 1, j - 1))
            i, j = i - 1, j - 1
        elif cost[i, j] == cost[i - 1, j] + 1:
            i -= 1
        else:
            j -= 1
    return pairs[::-1]


def _transcript_words(transcript):
    """Normalized words of a transcript given as text or as a file."""
    if isinstance(transcript, Path):
        try:
            text = transcript.read_bytes().decode("utf-8-sig")
        except OSError as error:
            raise InputError(transcript, f"cannot be read ({error.strerror})",
                             "give the path of an existing text file with the words spoken") from error
        except UnicodeDecodeError as error:
            raise InputError(transcript, f"is not UTF-8 text (byte {error.start} is invalid)",
                             "save the transcript as UTF-8 (for example: iconv -f latin1 -t utf-8)") from error
        where = transcript
    else:
        text, where = str(transcript), "the transcript"
    words = normalize_transcript(text)
    if not words:
        raise InputError(where, "has no words", "give the words spoken in the audio, or no transcript at all "
                                                "to recognize them")
    return words


def _check_textgrid(path, duration_s):
    """Read an existing alignment and check it against the audio's length and the phone set."""
    alignment = read_textgrid(path)
    if not alignment.phones:
        raise InputError(path, "has no phones in its phones tier", "give a TextGrid with the phones spoken")
    unknown = sorted({phone.label.upper() for phone in alignment.phones} - PHONES)
    if unknown:
        raise InputError(path, f"has phones that are not ARPAbet: {', '.join(unknown[:10])}",
                         "label the phones tier with ARPAbet phones (AA, AE, ... ZH), silence left empty")
    tolerance_s = max(0.5, 0.05 * duration_s)
    if abs(alignment.duration_s - duration_s) > tolerance_s:
        raise InputError(path, f"is {alignment.duration_s:.2f} s long but its audio is {duration_s:.2f} s",
                         "give the TextGrid made for this recording")
    phones = [dataclasses.replace(phone, label=phone.label.upper()) for phone in alignment.phones]
    return dataclasses.replace(alignment, phones=phones)


def _to_pcm(samples):
    """Float samples in [-1, 1] as dithered 16-bit integers, the decoder's input."""
    noise = np.random.default_rng(_DITHER_SEED).normal(0.0, _DITHER_LSB, len(samples))
    return np.clip(np.round(samples * 32767.0 + noise), -32768, 32767).astype(np.int16)


_DECODERS = {}


def _decoder(kind):
    """This process's pocketsphinx decoder of one kind ("align" or "recognize"), loaded on first use.

    Loading the acoustic model, dictionary and language model takes longer than aligning a short utterance,
    so a process that aligns many (``talkmesh animate --batch``) loads them once. The feature computation,
    whose cepstral mean pocketsphinx updates after every utterance, is made afresh (``reinit_feat``) before each,
    so an utterance aligns exactly as in a new process (words and phones equal, checked on four clips with and
    without transcript). Words added from espeak-ng stay in the dictionary (:func:`_add_missing_words`).
    """
    if kind not in _DECODERS:
        from pocketsphinx import Decoder

        if kind == "align":
            _ESPEAK_WORDS.clear()  # a new dictionary holds none of them
            decoder = Decoder(samprate=SAMPLE_RATE, loglevel="ERROR", lm=None, bestpath=False,
                              beam=BEAM, wbeam=BEAM, pbeam=BEAM)
        else:
            decoder = Decoder(samprate=SAMPLE_RATE, loglevel="ERROR", **RECOGNIZER)
        _DECODERS[kind] = decoder
    else:
        _DECODERS[kind].reinit_feat()
    return _DECODERS[kind]


def load_decoders(recognition=True):
    """Load the alignment decoder (and the recognizer) now rather than at the first :func:`align`."""
    _decoder("align")
    if recognition:
        _decoder("recognize")


def _recognize(audio_path, pcm):
    """Words recognized with pocketsphinx's bundled US English language model."""
    decoder = _decoder("recognize")
    decoder.start_utt()
    decoder.process_raw(pcm.tobytes(), full_utt=True)
    decoder.end_utt()
    words = [_word_name(segment.word) for segment in decoder.seg() or []]
    words = [word for word in words if word is not None]
    if not words:
        raise InputError(audio_path, "no words were recognized in it",
                         "give a transcript of the words spoken (and check that the file holds speech)")
    log.info(f"{audio_path}: recognized {' '.join(words)!r}")
    return words


_ESPEAK_WORDS = {}  # word -> ARPAbet phones given by espeak-ng to a decoder of this process (_DECODERS)


def _add_missing_words(decoder, words, source):
    """Give words the dictionary lacks a pronunciation from espeak-ng.

    The decoder is kept for the process (:func:`_decoder`): a word an earlier utterance added is in its dictionary
    already, with the pronunciation espeak-ng gives every time, and is reported again as not in the pronunciation
    dictionary, as in a new process.
    """
    missing = sorted({word for word in words if word in _ESPEAK_WORDS or decoder.lookup_word(word) is None})
    if not missing:
        return
    from talkmesh.corpus.espeak import phonemize_arpabet

    added, new = [], [word for word in missing if word not in _ESPEAK_WORDS]
    for word in missing:
        if word in _ESPEAK_WORDS:
            phones = _ESPEAK_WORDS[word]
        else:
            phones = [phone.upper() for phone in phonemize_arpabet(word) if phone.upper() in PHONES]
            if not phones:
                raise InputError(source, f'no pronunciation can be found for "{word}"',
                                 "spell the word out as it is spoken, in letters")
            decoder.add_word(word, " ".join(phones), update=word == new[-1])
            _ESPEAK_WORDS[word] = phones
        added.append(f"{word} /{' '.join(phones)}/")
    log.info(f"{source}: {len(added)} words not in the pronunciation dictionary, pronounced by espeak-ng: "
             + ", ".join(added))


def _align_words(decoder, pcm, words, audio_path):
    """Pass 1: word alignment. Returns ``(word, start_frame, end_frame_exclusive)``, silences as ``None``."""
    decoder.set_align_text(" ".join(words))
    decoder.start_utt()
    decoder.process_raw(pcm.tobytes(), full_utt=True)
    decoder.end_utt()
    segments = decoder.seg()
    if segments is None:
        raise _alignment_failure(audio_path)
    word_frames = [(_word_name(segment.word), segment.start_frame, segment.end_frame + 1)
                   for segment in segments]
    if [word for word, _, _ in word_frames if word is not None] != words:
        raise _alignment_failure(audio_path)
    return word_frames


def _align_phones(decoder, pcm, audio_path, offset_s):
    """Pass 2: phones inside the words of the last word pass. Returns word and phone segments."""
    try:
        decoder.set_alignment()
        decoder.start_utt()
        decoder.process_raw(pcm.tobytes(), full_utt=True)
        decoder.end_utt()
    except RuntimeError as error:
        raise _alignment_failure(audio_path) from error
    alignment = decoder.get_alignment()
    words, phones = [], []
    for word in alignment.words():
        name = _word_name(word.name)
        if name is not None:
            words.append(_segment(word, name, offset_s))
    for phone in alignment.phones():
        if phone.name in PHONES:
            phones.append(_segment(phone, phone.name, offset_s))
    return words, phones


def _cut_at_pauses(word_frames, pcm, max_frames):
    """Split a word alignment into pieces at most ``max_frames`` long where possible, cut in pauses.

    Each cut lies at the quietest 10 ms frame of a silence of at least :data:`MIN_PAUSE_S`, so no
    word is split. Returns ``(start_frame, end_frame, words)`` per piece.
    """
    total_frames = word_frames[-1][2]
    frame_length = SAMPLE_RATE // FRAMES_PER_S
    energy = np.square(pcm[:len(pcm) // frame_length * frame_length].astype(np.float64)).reshape(
        -1, frame_length).sum(axis=1)
    candidates = []
    for index, (word, start_frame, end_frame) in enumerate(word_frames):
        inside = 0 < index < len(word_frames) - 1
        if word is None and inside and end_frame - start_frame >= MIN_PAUSE_S * FRAMES_PER_S:
            quietest = start_frame + int(np.argmin(energy[start_frame:end_frame]))
            candidates.append((quietest, index))
    cuts = []
    piece_start, previous = 0, None
    for frame, index in candidates + [(total_frames, len(word_frames))]:
        if frame - piece_start > max_frames and previous is not None:
            cuts.append(previous)
            piece_start = previous[0]
        previous = (frame, index)
    pieces = []
    start_frame, start_index = 0, 0
    for end_frame, end_index in cuts + [(total_frames, len(word_frames))]:
        piece_words = [word for word, _, _ in word_frames[start_index:end_index] if word is not None]
        pieces.append((start_frame, end_frame, piece_words))
        start_frame, start_index = end_frame, end_index
    return pieces


def _word_name(name):
    """Dictionary word without its alternate-pronunciation mark; None for silence and fillers."""
    if name.startswith(("<", "[", "+")):
        return None
    return _ALTERNATE.sub("", name)


def _segment(entry, label, offset_s):
    return Segment(offset_s + _frame_time(entry.start), offset_s + _frame_time(entry.start + entry.duration), label)


def _frame_time(frame):
    """Time (s) of the boundary before ``frame``; the first frame's boundary is the start of the audio."""
    return frame / FRAMES_PER_S + FRAME_OFFSET_S if frame > 0 else 0.0


def _clip(segments, end_s):
    """Segments ending at most at ``end_s`` (the last frame can overhang the audio by a few ms)."""
    return [dataclasses.replace(segment, end_s=min(segment.end_s, end_s)) for segment in segments
            if segment.start_s < end_s]


def _alignment_failure(audio_path):
    return InputError(audio_path, "the speech could not be aligned to the transcript",
                      "check that the transcript holds exactly the words spoken, in order, and that the "
                      "recording is speech; split recordings longer than a few minutes")
