"""The work of the ``speaker_aligner`` rule: the corpus speaker's phone HMMs, trained and checked on his takes.

Its own module, so that the rules that only digitize or align the takes (`talkmesh.corpus.takes`) do not hold the
aligner's code in their digest: editing `talkmesh.corpus.speaker_align` reruns what aligns with it, not the corpus.
"""
import dataclasses

import numpy as np

from talkmesh.core.errors import InputError
from talkmesh.core.progress import log
from talkmesh.corpus import align as aligner
from talkmesh.corpus import speaker_align
from talkmesh.corpus.digitize import read_info
from talkmesh.corpus.takes import SAMPLE_RATE, Take, has_known_timing, within_span
from talkmesh.io.audio import read_audio
from talkmesh.io.textgrid import read_align, read_textgrid

VALIDATION_EVERY = 5
"""The speaker aligner is checked on every 5th take with known word timing, trained on the others."""

MIN_VALIDATED_TAKES = 10
"""Fewer takes with known word timing than this cannot check the speaker aligner; it is then not used. (On GRID
s1, trained on 20 takes it aligned his other takes worse than pocketsphinx, 76.8 against 84.3 % of word boundaries
within 40 ms; on 30, 85.7 %; on 50, 91.4 %; with 3 Gaussians a state, as the aligner had then.)"""


def train_speaker_aligner(audio_path, takes, info_path, textgrid_path, model_path):
    """Train the corpus speaker's phone HMMs (`talkmesh.corpus.speaker_align`) on the takes with known word timing.

    Parameters
    ----------
    audio_path : str or Path
        The digitized corpus audio (16 kHz mono).
    takes : list of Take or of dict
        Those whose transcript is a ``.align`` or ``.TextGrid`` file are trained on.
    info_path : str or Path
        The digitized corpus's ``info.json``.
    textgrid_path : str or Path
        The corpus alignment (`align_takes`): each take's phones, the pronunciations pocketsphinx chose.
    model_path : str or Path
        The `SpeakerModel` written (.npz).

    Raises
    ------
    InputError
        No take has a known word timing whose words are those aligned.
    """
    takes = [take if isinstance(take, Take) else Take(**take) for take in takes]
    info = read_info(info_path)
    fps = info["fps"]
    clips = info.get("clips") or [{"name": takes[0].name, "start_frame": 0, "frame_count": info["frame_count"]}]
    by_name = {take.name: take for take in takes}
    samples, _ = read_audio(audio_path, sample_rate=SAMPLE_RATE)
    corpus = read_textgrid(textgrid_path)
    training, timings, skipped = [], [], []
    for clip in clips:
        take = by_name[clip["name"]]
        if not has_known_timing(take):
            continue
        start_s, duration_s = clip["start_frame"] / fps, clip["frame_count"] / fps
        first = round(start_s * SAMPLE_RATE)
        features = speaker_align.acoustic_features(samples[first:first + round(duration_s * SAMPLE_RATE)])
        aligned = within_span(corpus, start_s, start_s + duration_s)
        known = read_align(take.transcript) if take.transcript.endswith(".align") else read_textgrid(take.transcript)
        units = speaker_align.known_units(aligned, known, len(features))
        if units is None:
            skipped.append(take.name)
            continue
        training.append((features, units))
        timings.append((aligned, known))
    if skipped:
        log.warning(f"speaker aligner: {len(skipped)} takes left out, their known words not those aligned or "
                    f"shorter than their phones: {', '.join(skipped[:10])}")
    if not training:
        raise InputError(info_path, "has no take with a known word timing (.align or .TextGrid transcript) whose "
                                    "words are those aligned, to learn the speaker's voice from",
                         "give the corpus's takes their word timing, or set align.corpus_speaker to false")
    validation = np.full(2, np.nan)
    if len(training) >= MIN_VALIDATED_TAKES:
        held = range(VALIDATION_EVERY - 1, len(training), VALIDATION_EVERY)
        trial = speaker_align.train_speaker_model([take for k, take in enumerate(training) if k not in held])
        errors = [[aligner.boundary_errors_ms(aligned, known).words_ms for aligned, known in
                   (timings[k] for k in held)],
                  [aligner.boundary_errors_ms(speaker_align.realign(trial, training[k][0], timings[k][0]),
                                              timings[k][1]).words_ms for k in held]]
        validation = np.array([np.mean(np.concatenate(part) <= 40.0) for part in errors])
    model = dataclasses.replace(speaker_align.train_speaker_model(training), validation=validation)
    speaker_align.write_speaker_model(model_path, model)
    if np.isnan(validation).any():
        log.warning(f"speaker aligner: {len(training)} takes, fewer than {MIN_VALIDATED_TAKES} takes to check the "
                    "phone models on, so the utterances keep pocketsphinx's alignment; more takes with known word "
                    "timing would help")
        return
    log.info(f"speaker aligner: {len(training)} takes, {len(model.names)} states. Word boundaries within 40 ms of "
             f"the known timing on every {VALIDATION_EVERY}th take, trained on the others: pocketsphinx "
             f"{validation[0]:.1%}, realigned {validation[1]:.1%}")
    if not model.helps():
        log.warning("speaker aligner: the phone models did not beat pocketsphinx on the validation takes, so the "
                    "utterances keep pocketsphinx's alignment; more takes with known word timing would help")
