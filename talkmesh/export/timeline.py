"""The word, phone and viseme timeline of an utterance (TSV and JSON), and an animation's frame rate.
"""
import json
import re

import numpy as np

from talkmesh.core.errors import InputError
from talkmesh.io.atomic import atomic_path
from talkmesh.io.textgrid import SILENCE

# The 15 visemes of the Oculus/Meta Lipsync SDK (also Ready Player Me's and many avatar SDKs' viseme morphs).
VISEMES = ("sil", "PP", "FF", "TH", "DD", "kk", "CH", "SS", "nn", "RR", "aa", "E", "ih", "oh", "ou")

# ARPAbet (CMUdict's 39 phones) to those visemes. Vowels go by the mouth shape they start with; /h/ takes the
# back-consonant shape (as Amazon Polly's viseme set does), /j/ the spread ih and /w/ the rounded ou.
ARPABET_TO_VISEME = {
    "P": "PP", "B": "PP", "M": "PP",
    "F": "FF", "V": "FF",
    "TH": "TH", "DH": "TH",
    "T": "DD", "D": "DD",
    "K": "kk", "G": "kk", "NG": "kk", "HH": "kk",
    "CH": "CH", "JH": "CH", "SH": "CH", "ZH": "CH",
    "S": "SS", "Z": "SS",
    "N": "nn", "L": "nn",
    "R": "RR", "ER": "RR",
    "AA": "aa", "AE": "aa", "AH": "aa", "AY": "aa", "AW": "aa",
    "EH": "E", "EY": "E",
    "IH": "ih", "IY": "ih", "Y": "ih",
    "AO": "oh", "OW": "oh", "OY": "oh",
    "UH": "ou", "UW": "ou", "W": "ou",
    SILENCE: "sil",
}


def _fill_silence(segments, duration_s):
    """The segments with every gap (and the lead-in and tail) labelled SIL, so the tier covers the audio."""
    filled, time_s = [], 0.0
    for segment in segments:
        if segment.start_s > time_s + 1e-9:
            filled.append((time_s, segment.start_s, SILENCE))
        filled.append((segment.start_s, segment.end_s, segment.label))
        time_s = max(time_s, segment.end_s)
    if duration_s > time_s + 1e-9:
        filled.append((time_s, duration_s, SILENCE))
    return filled


def build_timeline(alignment, viseme_of=ARPABET_TO_VISEME, where="the alignment"):
    """Words, phones and visemes of an alignment as start/end/label intervals.

    Parameters
    ----------
    alignment : talkmesh.io.textgrid.Alignment
    viseme_of : mapping or callable
        ARPAbet phone (no stress digit) to viseme label.
    where : str
        The alignment's file, for the error message.

    Returns
    -------
    dict
        ``words``, ``phones`` (silence filled in as ``SIL``) and ``visemes`` (silence as ``sil``, neighbouring
        phones of one viseme merged), each a list of ``{"start_s", "end_s", "label"}``.

    Raises
    ------
    InputError
        When a phone has no viseme.
    """
    lookup = viseme_of.get if hasattr(viseme_of, "get") else viseme_of
    phones = _fill_silence(alignment.phones, alignment.duration_s)
    visemes = []
    for start_s, end_s, label in phones:
        viseme = lookup(re.sub(r"\d$", "", label.upper()))
        if viseme is None:
            raise InputError(where, f"phone {label!r} at {start_s:.3f} s has no viseme",
                             "use ARPAbet phones, or pass a viseme_of table that covers it")
        if visemes and visemes[-1][2] == viseme and abs(visemes[-1][1] - start_s) < 1e-9:
            visemes[-1] = (visemes[-1][0], end_s, viseme)
        else:
            visemes.append((start_s, end_s, viseme))

    def intervals(rows):
        return [{"start_s": round(float(start_s), 6), "end_s": round(float(end_s), 6), "label": label}
                for start_s, end_s, label in rows]

    words = [(word.start_s, word.end_s, word.label) for word in alignment.words]
    return {"words": intervals(words), "phones": intervals(phones), "visemes": intervals(visemes)}


def write_timeline(tsv_path, json_path, alignment, viseme_of=ARPABET_TO_VISEME, where="the alignment"):
    """Write the word, phone and viseme timeline as TSV and JSON.

    The TSV has the columns ``tier start_s end_s label`` (tiers ``word``, ``phone``, ``viseme``, in that order,
    each in time order). The JSON is ``{"duration_s", "viseme_set", "words", "phones", "visemes"}`` with the
    intervals of :func:`build_timeline`. Times are seconds from the start of the audio.

    Returns
    -------
    dict
        The timeline written.
    """
    timeline = build_timeline(alignment, viseme_of, where)
    rows = ["tier\tstart_s\tend_s\tlabel"]
    for tier, key in (("word", "words"), ("phone", "phones"), ("viseme", "visemes")):
        rows += [f"{tier}\t{item['start_s']:.6f}\t{item['end_s']:.6f}\t{item['label']}" for item in timeline[key]]
    document = {"duration_s": float(alignment.duration_s),
                "viseme_set": list(VISEMES) if viseme_of is ARPABET_TO_VISEME else None, **timeline}
    with atomic_path(tsv_path) as temporary:
        temporary.write_text("\n".join(rows) + "\n", encoding="utf-8")
    with atomic_path(json_path) as temporary:
        temporary.write_text(json.dumps(document, indent=1) + "\n", encoding="utf-8")
    return timeline


def animation_fps(fps, track_path=None):
    """The frame rate of an animation: given, or the rate of the video its track came from."""
    if fps is not None:
        return float(fps)
    with np.load(track_path) as track:
        return float(track["fps"])
