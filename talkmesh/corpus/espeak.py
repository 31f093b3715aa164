"""Speech synthesis with phoneme and word timing, through the libespeak-ng bundled by ``espeakng-loader``.

No system espeak is used: the library and its data come from the wheel and are loaded with ctypes, once,
on first use. Calls are serialised by a lock (espeak-ng keeps one global synthesiser).

Timing comes from espeak's own events: a PHONEME event marks where a phoneme starts, so a phoneme ends
where the next one starts; a WORD event marks a word of the text by character position. Two espeak
quirks are handled here:

- WORD events often come a few tens of milliseconds before the word's first phoneme (inside the previous
  word's last phoneme), so word times are taken from the word's phonemes, not from the WORD event.
- espeak joins some function-word pairs ("of the", "for the", "in the") into one WORD event, and splits
  some tokens ("$42") into several. Events inside one token are merged; a joined pair is split back at
  the phoneme count of each word spoken alone when the counts agree, else it stays one entry ("of the").

Not reproducible across calls: espeak-ng 1.52 keeps state between syntheses (not reset by re-initialising,
not fixed by seeding its generator), so the same text spoken again can differ by a few milliseconds per
phoneme. The sequence of calls in a fresh process is reproducible.
"""
import ctypes
import dataclasses
import os
import string
import threading

import espeakng_loader
import numpy as np

from talkmesh.core.errors import InputError

SAMPLE_RATE = 22050

_AUDIO_OUTPUT_SYNCHRONOUS = 2
_INITIALIZE_PHONEME_EVENTS = 0x0001
_INITIALIZE_DONT_EXIT = 0x8000
_CHARS_UTF8 = 1
_POSITION_CHARACTER = 1
_ENDPAUSE = 0x1000
_EVENT_LIST_TERMINATED = 0
_EVENT_WORD = 1
_EVENT_PHONEME = 7
_PARAMETER_RATE = 1
_PARAMETER_PITCH = 3
_PAUSES = ("_", "_:", "_!", "_|", "_::")
_STRESS_AND_LENGTH_MARKS = str.maketrans("", "", "',%=:")
_PUNCTUATION = string.punctuation.replace("'", "") + "\u2018\u2019\u201c\u201d\u2013\u2014"

# espeak-ng en-us mnemonic (stress and length marks removed) -> ARPAbet phones (CMU / pocketsphinx en-us).
# r-coloured diphthongs and syllabic consonants become two phones; espeak's palatal linking mark ";" is
# no sound of its own. Covers every phoneme defined in espeak-ng 1.52's en and en-us phoneme tables and
# the base-table phonemes their rules emit (found by phonemizing all 126k words of cmudict-en-us).
_ARPABET = {
    # pauses
    "_": "SIL", "_!": "SIL", "_|": "SIL",
    # vowels
    "@": "AH", "@-": "AH", "@2": "AH", "@5": "AH", "@#": "AH", "V": "AH", "a#": "AH", "a#2": "AH",
    "a": "AE", "aa": "AE", "a2": "AE",
    "A": "AA", "A#": "AA", "A~": "AA", "0": "AA", "0#": "AA", "02": "AA",
    "O": "AO", "O2": "AO", "O~": "AO",
    "E": "EH", "E#": "EH", "E2": "EH", "e#": "EH",
    "e": "EY", "eI": "EY",
    "I": "IH", "I#": "IH", "I2": "IH", "I2#": "IH",
    "i": "IY",
    "U": "UH", "u": "UW",
    "o": "OW", "oU": "OW", "oU#": "OW",
    "3": "ER", "VR": "ER",
    "aI": "AY", "aU": "AW", "OI": "OY",
    "A@": "AA R", "O@": "AO R", "o@": "AO R", "e@": "EH R", "U@": "UH R",
    "i@": "IH R", "i@3": "IH R", "IR": "IH R",
    "aI@": "AY ER", "aI3": "AY ER", "aU@": "AW ER",
    "@L": "AH L", "n-": "AH N", "m-": "AH M", "l-": "AH L", "r-": "R",
    # consonants
    "p": "P", "b": "B", "t": "T", "t#": "T", "t2": "T", "?": "T", "d": "D", "d#": "D", "k": "K", "g": "G",
    "x": "K", "f": "F", "v": "V", "T": "TH", "D": "DH", "s": "S", "z": "Z", "z#": "Z", "z/2": "Z",
    "S": "SH", "Z": "ZH", "h": "HH", "tS": "CH", "dZ": "JH", "m": "M", "n": "N", "N": "NG",
    "l": "L", "l#": "L", "r": "R", "r/": "R", "w": "W", "w#": "W", "j": "Y",
    ";": "",
}


@dataclasses.dataclass
class Utterance:
    """Synthesized speech and its timing.

    Attributes
    ----------
    audio : (n,) float32
        Mono samples in [-1, 1].
    sample_rate : int
        Samples per second (22050).
    phonemes : list of (start_s, end_s, mnemonic)
        espeak phonemes with stress marks, tiling [0, duration] without gaps; pauses are ``_`` or ``_:``.
    words : list of (start_s, end_s, text)
        Words of the text, from the start of their first phoneme to the end of their last.
    """

    audio: np.ndarray
    sample_rate: int
    phonemes: list
    words: list

    @property
    def duration_s(self):
        return len(self.audio) / self.sample_rate

    def arpabet(self):
        """Timed ARPAbet phones, with an espeak phoneme that maps to two phones split in equal halves.

        Returns
        -------
        list of (start_s, end_s, phone)
            Phones of the pocketsphinx en-us set plus SIL, tiling the utterance like ``phonemes``.
        """
        phones = []
        for start, end, mnemonic in self.phonemes:
            mapped = to_arpabet(mnemonic).split()
            if not mapped:  # a mark without sound: its time belongs to the phone before
                if phones:
                    phones[-1] = (phones[-1][0], end, phones[-1][2])
                continue
            step = (end - start) / len(mapped)
            phones.extend((start + i * step, start + (i + 1) * step, phone) for i, phone in enumerate(mapped))
        return phones


class _Id(ctypes.Union):
    _fields_ = [("number", ctypes.c_int), ("name", ctypes.c_char_p), ("string", ctypes.c_char * 8)]


class _Event(ctypes.Structure):
    _fields_ = [("type", ctypes.c_int), ("unique_identifier", ctypes.c_uint), ("text_position", ctypes.c_int),
                ("length", ctypes.c_int), ("audio_position", ctypes.c_int), ("sample", ctypes.c_int),
                ("user_data", ctypes.c_void_p), ("id", _Id)]


_SynthCallback = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.POINTER(ctypes.c_short), ctypes.c_int,
                                  ctypes.POINTER(_Event))

_lock = threading.Lock()
_library = None
_phonemized_since_synthesis = False
_chunks = []   # int16 audio blocks of the synthesis in progress
_events = []   # (type, text_position, length, sample, mnemonic) of the synthesis in progress


@_SynthCallback
def _collect(samples, count, events):
    if count > 0:
        _chunks.append(np.ctypeslib.as_array(samples, shape=(count,)).copy())
    index = 0
    while events[index].type != _EVENT_LIST_TERMINATED:
        event = events[index]
        if event.type in (_EVENT_WORD, _EVENT_PHONEME):
            mnemonic = event.id.string.decode("ascii", "replace") if event.type == _EVENT_PHONEME else None
            # ``sample`` is the event's exact sample index (audio_position is it in whole milliseconds)
            _events.append((event.type, event.text_position, event.length, event.sample, mnemonic))
        index += 1
    return 0


def _espeak():
    """The initialised library (call with ``_lock`` held)."""
    global _library
    if _library is None:
        library = ctypes.CDLL(espeakng_loader.get_library_path())
        library.espeak_Initialize.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_char_p, ctypes.c_int]
        library.espeak_SetVoiceByName.argtypes = [ctypes.c_char_p]
        library.espeak_SetParameter.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_int]
        library.espeak_GetParameter.argtypes = [ctypes.c_int, ctypes.c_int]
        library.espeak_Synth.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_uint, ctypes.c_int,
                                         ctypes.c_uint, ctypes.c_uint, ctypes.c_void_p, ctypes.c_void_p]
        library.espeak_TextToPhonemes.argtypes = [ctypes.POINTER(ctypes.c_void_p), ctypes.c_int, ctypes.c_int]
        library.espeak_TextToPhonemes.restype = ctypes.c_char_p
        # espeak wants the directory that contains espeak-ng-data
        data_parent = os.path.dirname(espeakng_loader.get_data_path())
        rate = library.espeak_Initialize(_AUDIO_OUTPUT_SYNCHRONOUS, 0, data_parent.encode(),
                                         _INITIALIZE_PHONEME_EVENTS | _INITIALIZE_DONT_EXIT)
        if rate != SAMPLE_RATE:
            raise RuntimeError(f"libespeak-ng at {espeakng_loader.get_library_path()} failed to initialise "
                               f"(returned {rate})")
        library.espeak_SetSynthCallback(_collect)
        _library = library
    return _library


def _set_voice(library, voice):
    if library.espeak_SetVoiceByName(voice.encode()) != 0:
        raise InputError(f"voice {voice!r}", "is not an espeak-ng voice", "use a voice name such as 'en-us'")


def synthesize(text, voice="en-us", rate_wpm=None, pitch=None):
    """Speak ``text`` with espeak-ng and return the audio with phoneme and word timing.

    Parameters
    ----------
    text : str
        What to say (plain text, UTF-8).
    voice : str
        espeak-ng voice name.
    rate_wpm : int, optional
        Speaking rate in words per minute (80..450); espeak's default (175) if None.
    pitch : int, optional
        Base pitch 0..100; espeak's default (50) if None.

    Returns
    -------
    Utterance
        ``audio`` (n,) float32 at 22050 Hz, ending after the final pause; ``phonemes`` and ``words``.
    """
    if not text.strip():
        raise ValueError("synthesize needs non-empty text")
    encoded = text.encode("utf-8")
    with _lock:
        library = _espeak()
        _set_voice(library, voice)
        for parameter, value in ((_PARAMETER_RATE, rate_wpm), (_PARAMETER_PITCH, pitch)):
            default = library.espeak_GetParameter(parameter, 0)
            library.espeak_SetParameter(parameter, default if value is None else int(value), 0)
        global _phonemized_since_synthesis
        if _phonemized_since_synthesis:
            # after 25 or more espeak_TextToPhonemes calls, the next synthesis loses its first events;
            # one throwaway synthesis clears that state
            library.espeak_Synth(b".", 2, 0, _POSITION_CHARACTER, 0, _CHARS_UTF8, None, None)
            library.espeak_Synchronize()
            _phonemized_since_synthesis = False
        _chunks.clear()
        _events.clear()
        buffer = ctypes.create_string_buffer(encoded)
        status = library.espeak_Synth(buffer, len(encoded) + 1, 0, _POSITION_CHARACTER, 0,
                                      _CHARS_UTF8 | _ENDPAUSE, None, None)
        library.espeak_Synchronize()
        if status != 0:
            raise RuntimeError(f"espeak_Synth failed with status {status} on {text[:40]!r}")
        pcm = np.concatenate(_chunks) if _chunks else np.zeros(0, np.int16)
        events = list(_events)
    last_sample = max((event[3] for event in events), default=0)
    if len(pcm) < last_sample:  # the audio must outlast every event
        pcm = np.concatenate([pcm, np.zeros(last_sample - len(pcm), np.int16)])
    audio = (pcm.astype(np.float32) / 32768.0)
    phonemes, owners = _phoneme_intervals(events, len(pcm))
    words = _word_intervals(text, events, phonemes, owners, voice)
    phonemes, words = _stops_start_at_closure(phonemes, words, audio)
    return Utterance(audio=audio, sample_rate=SAMPLE_RATE, phonemes=phonemes, words=words)


STOP_PHONES = {"P", "B", "T", "D", "K", "G", "CH", "JH"}
MAX_CLOSURE_S = 0.15  # stop closures are shorter than this


def _stops_start_at_closure(phonemes, words, audio):
    """Move each stop's start (and the end of what comes before) back over the silence of its closure.

    espeak-ng renders the closure of a stop as digital silence and times the stop from its burst, giving
    the closure to the phoneme before. Phonetic labelling (TIMIT, the corpora pocketsphinx was trained on)
    counts the closure as part of the stop, and so do the lips: they are shut during a /p/'s closure.
    """
    moves = {}
    for (_, previous_end, _), (start, _, mnemonic) in zip(phonemes, phonemes[1:]):
        if to_arpabet(mnemonic).split()[:1] and to_arpabet(mnemonic).split()[0] in STOP_PHONES:
            burst = round(start * SAMPLE_RATE)
            window = audio[max(0, burst - round(MAX_CLOSURE_S * SAMPLE_RATE)):burst]
            quiet = np.abs(window[::-1]) < 1e-4
            closure = len(quiet) if quiet.all() else int(np.argmin(quiet))
            if 0.005 * SAMPLE_RATE <= closure < len(quiet):
                moves[start] = start - closure / SAMPLE_RATE
    if not moves:
        return phonemes, words

    def moved(intervals):
        shifted = [(moves.get(start, start), moves.get(end, end), label) for start, end, label in intervals]
        return [(start, max(end, start), label) for start, end, label in shifted]

    return moved(phonemes), moved(words)


def _phoneme_intervals(events, n_samples):
    """Phoneme intervals tiling [0, n_samples] and, per interval, the index of its WORD event (or -1)."""
    starts, mnemonics, owners = [], [], []
    word = -1
    for kind, _, _, sample, mnemonic in events:
        if kind == _EVENT_WORD:
            word += 1
            continue
        if starts and sample < starts[-1]:
            raise RuntimeError(f"espeak phoneme events went back in time at {mnemonic!r}")
        starts.append(sample)
        mnemonics.append(mnemonic)
        owners.append(-1 if mnemonic in _PAUSES else word)
    if not starts or starts[0] > 0:
        starts.insert(0, 0)
        mnemonics.insert(0, "_")
        owners.insert(0, -1)
    ends = starts[1:] + [n_samples]
    intervals, kept_owners = [], []
    for start, end, mnemonic, owner in zip(starts, ends, mnemonics, owners):
        if end == start:  # espeak sometimes starts two phonemes at one sample (e.g. "well-known")
            continue
        if mnemonic in _PAUSES and intervals and intervals[-1][2] in _PAUSES:  # "_:" then "_": one pause
            intervals[-1] = (intervals[-1][0], end / SAMPLE_RATE, intervals[-1][2])
            continue
        intervals.append((start / SAMPLE_RATE, end / SAMPLE_RATE, mnemonic))
        kept_owners.append(owner)
    return intervals, kept_owners


def _tokens(text):
    """Whitespace-separated tokens as (first_char, end_char, word) with outer punctuation stripped."""
    tokens, position = [], 0
    for raw in text.split():
        first = text.index(raw, position)
        position = first + len(raw)
        tokens.append((first, position, raw.strip(_PUNCTUATION)))
    return tokens


def _word_intervals(text, events, phonemes, owners, voice):
    """Words as (start_s, end_s, text): WORD events mapped onto the text's tokens, timed by their phonemes."""
    tokens = _tokens(text)
    token_of_event = []
    for kind, text_position, _, _, _ in events:
        if kind == _EVENT_WORD:  # text_position counts characters from 1
            character = text_position - 1
            token_of_event.append(next((i for i, (first, end, _) in enumerate(tokens) if first <= character < end),
                                       None))
    groups = []  # [first_token, last_token, phoneme indices]
    for event_index, token in enumerate(token_of_event):
        members = [i for i, owner in enumerate(owners) if owner == event_index]
        if token is None or not members:
            continue
        if groups and groups[-1][0] == token:  # several events in one token ("$42")
            groups[-1][2].extend(members)
            continue
        if groups:
            groups[-1][1] = max(groups[-1][1], token - 1)
        groups.append([token, token, members])
    if groups:
        groups[-1][1] = len(tokens) - 1
    words = []
    for first_token, last_token, members in groups:
        names = [tokens[i][2] for i in range(first_token, last_token + 1) if tokens[i][2]]
        for name, indices in _split_joined(names, members, phonemes, voice):
            words.append((phonemes[indices[0]][0], phonemes[indices[-1]][1], name))
    return words


def _split_joined(names, members, phonemes, voice):
    """Split one WORD event spoken over several words ("of the") where each next word's first phoneme
    sits at the phoneme count of the words before it, spoken alone; else keep them as one entry."""
    if len(names) > 1:
        bounds, position = [0], 0
        for previous, name in zip(names, names[1:]):
            position += len(_phoneme_mnemonics(previous, voice))
            first = _strip_marks(_phoneme_mnemonics(name, voice)[0])
            if position >= len(members) or _strip_marks(phonemes[members[position]][2]) != first:
                return [(" ".join(names), members)]
            bounds.append(position)
        bounds.append(len(members))
        return [(name, members[bounds[i]:bounds[i + 1]]) for i, name in enumerate(names)]
    return [(" ".join(names), members)]


def _strip_marks(mnemonic):
    return mnemonic.translate(_STRESS_AND_LENGTH_MARKS)


def _phoneme_mnemonics(text, voice="en-us"):
    """espeak mnemonics (with stress marks) of ``text`` by letter-to-sound and dictionary, no timing."""
    encoded = ctypes.create_string_buffer(text.encode("utf-8"))
    pointer = ctypes.c_void_p(ctypes.addressof(encoded))
    separator = ord(" ") << 8  # bits 8-23 of phonememode: the character between phoneme names
    mnemonics = []
    global _phonemized_since_synthesis
    with _lock:
        _phonemized_since_synthesis = True
        library = _espeak()
        _set_voice(library, voice)
        while pointer.value:  # one clause per call; espeak advances the pointer, NULL at the end
            clause = library.espeak_TextToPhonemes(ctypes.byref(pointer), _CHARS_UTF8, separator)
            mnemonics.extend(clause.decode("ascii", "replace").split())
    return mnemonics


def to_arpabet(espeak_mnemonic):
    """ARPAbet for one espeak-ng en-us phoneme mnemonic, ignoring stress (``'`` ``,``) and length (``:``).

    Parameters
    ----------
    espeak_mnemonic : str
        For example ``"'aI"``, ``"3:"``, ``"_:"``.

    Returns
    -------
    str
        One phone of the CMU set (``"AY"``), ``"SIL"`` for pauses, two phones separated by a space for
        r-coloured diphthongs and syllabic consonants (``"A@"`` -> ``"AA R"``, ``"n-"`` -> ``"AH N"``), or
        ``""`` for a mark without sound of its own (``";"``).

    Raises
    ------
    KeyError
        For a mnemonic the table does not know.
    """
    key = _strip_marks(espeak_mnemonic) or "_"  # "_:" loses its ":" and stays a pause
    try:
        return _ARPABET[key]
    except KeyError:
        raise KeyError(f"espeak phoneme {espeak_mnemonic!r} has no ARPAbet mapping; add {key!r} to "
                       f"talkmesh.corpus.espeak._ARPABET") from None


def phonemize_arpabet(word):
    """Letter-to-sound pronunciation of one word in ARPAbet without stress digits.

    For words missing from a pronunciation dictionary. Pauses are dropped, and an ``R`` right after
    ``R`` or ``ER`` is dropped, as in CMU transcriptions ("serious" is S IH R IY AH S, not S IH R R ...).

    Parameters
    ----------
    word : str

    Returns
    -------
    list of str
        For example ``phonemize_arpabet("talkmesh") == ["T", "AO", "K", "M", "EH", "SH"]``.
    """
    phones = []
    for mnemonic in _phoneme_mnemonics(word):
        for phone in to_arpabet(mnemonic).split():
            if phone == "SIL" or (phone == "R" and phones and phones[-1] in ("R", "ER")):
                continue
            phones.append(phone)
    if not phones:
        raise ValueError(f"espeak gives no pronunciation for {word!r}")
    return phones
