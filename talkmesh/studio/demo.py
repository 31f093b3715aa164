"""The demo studio's products on disk: the rig folder, recordings with their truth, films, contact sheet.

These are the functions the workflow's demo rules call; each writes atomically.
"""
from pathlib import Path

import numpy as np

from talkmesh.core.features import FEATURE_NAMES
from talkmesh.io.audio import write_wav
from talkmesh.io.ply import write_ply
from talkmesh.io.records import write_json, write_npz, write_text
from talkmesh.studio import performance
from talkmesh.studio.sentences import corpus_and_held_out


def write_rig(rig, folder):
    """The rig as example meshes a user would bring: ``neutral.ply``, one PLY per expression at full weight,
    ``feature_vertices.json`` (48 ids in tracking-point order) and ``regions.json``."""
    folder = Path(folder)
    write_ply(folder / "neutral.ply", rig.neutral, rig.faces)
    for name, offsets in rig.shapes.items():
        write_ply(folder / f"{name}.ply", rig.neutral + offsets, rig.faces)
    write_json(folder / "feature_vertices.json",
               {"names": list(FEATURE_NAMES), "vertices": [int(v) for v in rig.feature_vertices]})
    write_json(folder / "regions.json", {name: [int(v) for v in ids] for name, ids in rig.regions.items()})


def corpus_sentences(seconds, held_out_count):
    """Corpus sentences in order, cycling the list, until their speech lasts at least ``seconds``."""
    sentences, _ = corpus_and_held_out(held_out_count)
    chosen, total = [], performance.LEAD_S
    while total < seconds:
        sentence = sentences[len(chosen) % len(sentences)]
        chosen.append(sentence)
        total += performance.espeak.synthesize(sentence).duration_s + performance.PAUSE_S
    return chosen


def held_out_sentence(number, held_out_count):
    """The ``number``-th (1-based) held-out sentence."""
    return corpus_and_held_out(held_out_count)[1][number - 1]


def held_out_seed(seed, number):
    """The performance seed of the ``number``-th (1-based) held-out sentence: its own, and none the corpus's
    (``seed``) or another sentence's for fewer than 1,000 held-out sentences."""
    return seed * 1000 + number


def record(rig, sentences, camera, seed, truth_path, audio_path, transcript_path, points_path=None):
    """Speak, perform and write one recording's truth, audio and transcript (one sentence per line).

    With ``points_path``, also write the 48 feature points of the first frame (the user's clicks)."""
    speech = performance.speak(sentences)
    result = performance.perform(rig, speech, camera, seed)
    frame_count = len(result["weights"])
    padded = np.zeros(int(round(frame_count / performance.FPS * speech.sample_rate)), np.float32)
    padded[:min(len(padded), len(speech.audio))] = speech.audio[:len(padded)]
    write_npz(truth_path, result)
    write_wav(audio_path, padded, speech.sample_rate)
    write_text(transcript_path, "\n".join(sentences) + "\n")
    if points_path is not None:
        write_json(points_path, {"frame": 0, "names": list(FEATURE_NAMES),
                                 "points": [[round(float(x), 4), round(float(y), 4)] for x, y in result["points"][0]]})
    return result


def load_performance(truth_path):
    """The parts of a recording the renderer needs (without the large vertex array)."""
    with np.load(truth_path) as data:
        return {key: data[key] for key in ("weights", "R", "T")}


def chunk_range(frame_count, chunk, chunks):
    """Frames [start, stop) of chunk ``chunk`` of ``chunks`` equal parts."""
    return frame_count * chunk // chunks, frame_count * (chunk + 1) // chunks
