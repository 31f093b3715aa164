"""The corpus speaker's phone HMMs: trained on known word timing, they move an aligner's boundaries to his."""
import logging

import numpy as np
import pytest

from talkmesh.core.errors import InputError
from talkmesh.corpus import speaker_align
from talkmesh.corpus.align import align, boundary_errors_ms
from talkmesh.io.audio import read_audio
from talkmesh.corpus.takes import Take
from talkmesh.stages.speaker_aligner import train_speaker_aligner
from talkmesh.io.audio import write_wav
from talkmesh.io.records import write_json, write_npz
from talkmesh.io.textgrid import Alignment, Segment, read_align, write_textgrid

from conftest import real_data

RATE = 16000
# each phone of the made-up speech is a chord of its own; silence is faint noise
CHORDS = {"AA": (300, 1100), "B": (180, 2400), "IY": (270, 2900), "S": (3900, 5200), "M": (250, 900),
          "UW": (320, 800), "T": (2500, 4500)}
WORDS = {"bas": ["B", "AA", "S"], "me": ["M", "IY"], "too": ["T", "UW"], "soo": ["S", "UW"]}


def made_recording(rng, words):
    """Speech made of chords, with its true phone and word timing: (samples (n,) float32, Alignment)."""
    pieces, phones, spoken, time_s = [rng.normal(0, 0.003, int(0.3 * RATE))], [], [], 0.3
    for word in words:
        start_s = time_s
        for phone in WORDS[word]:
            length = int(rng.uniform(0.10, 0.18) * RATE)
            t = np.arange(length) / RATE
            low, high = CHORDS[phone]
            pieces.append(0.3 * np.sin(2 * np.pi * low * t) + 0.2 * np.sin(2 * np.pi * high * t)
                          + rng.normal(0, 0.01, length))
            phones.append(Segment(time_s, time_s + length / RATE, phone))
            time_s += length / RATE
        spoken.append(Segment(start_s, time_s, word))
    pieces.append(rng.normal(0, 0.003, int(0.3 * RATE)))
    samples = np.concatenate(pieces).astype(np.float32)
    return samples, Alignment(words=spoken, phones=phones, duration_s=len(samples) / RATE)


def shifted(alignment, rng, late_s=0.05, spread_s=0.02):
    """An aligner's guess: every inner boundary late by ``late_s`` give or take ``spread_s`` (phones of at least
    0.1 s keep their order)."""
    edges = sorted({round(p.start_s, 4) for p in alignment.phones} | {round(p.end_s, 4) for p in alignment.phones})
    moved = {edge: edge + late_s + rng.uniform(-spread_s, spread_s) for edge in edges[1:-1]}
    moved.update({edges[0]: edges[0], edges[-1]: edges[-1]})

    def move(segment):
        return Segment(moved[round(segment.start_s, 4)], moved[round(segment.end_s, 4)], segment.label)

    return Alignment(words=[move(w) for w in alignment.words], phones=[move(p) for p in alignment.phones],
                     duration_s=alignment.duration_s)


def sentences(rng, count):
    vocabulary = list(WORDS)
    return [made_recording(rng, [vocabulary[k] for k in rng.integers(0, len(vocabulary), 4)]) for _ in range(count)]


@pytest.fixture(scope="module")
def trained():
    rng = np.random.default_rng(3)
    takes = []
    for samples, truth in sentences(rng, 16):
        features = speaker_align.acoustic_features(samples)
        units = speaker_align.known_units(shifted(truth, rng), truth, len(features))
        assert units is not None
        takes.append((features, units))
    return speaker_align.train_speaker_model(takes), rng


def test_a_guess_30_to_70_ms_late_is_brought_back_to_the_speakers_boundaries(trained):
    model, rng = trained
    before, after = [], []
    for samples, truth in sentences(rng, 6):
        guess = shifted(truth, rng)
        new = speaker_align.realign(model, speaker_align.acoustic_features(samples), guess)
        assert [w.label for w in new.words] == [w.label for w in truth.words]
        assert [p.label for p in new.phones] == [p.label for p in truth.phones]
        before.append(boundary_errors_ms(guess, truth).phones_ms)
        after.append(boundary_errors_ms(new, truth).phones_ms)
    before, after = np.concatenate(before), np.concatenate(after)
    # measured: mean phone boundary error 42.6 ms -> 6.7 ms, all within 20 ms (the largest 18 ms)
    assert np.mean(before) > 30 and np.mean(after) < 10 and np.mean(after <= 20) >= 0.9


def test_speech_aligned_from_the_recording_s_first_row_to_its_last_still_gets_its_silences(trained):
    model, rng = trained
    samples, truth = made_recording(rng, ["bas", "me", "too"])  # 0.3 s of silence before and after

    def stretched(segment, first, last):
        return Segment(0.0 if first else segment.start_s, truth.duration_s if last else segment.end_s, segment.label)

    # pocketsphinx's guess with no silence at either end: the first word from 0 s, the last to the end
    guess = Alignment(words=[stretched(w, i == 0, i == len(truth.words) - 1) for i, w in enumerate(truth.words)],
                      phones=[stretched(p, i == 0, i == len(truth.phones) - 1) for i, p in enumerate(truth.phones)],
                      duration_s=truth.duration_s)
    new = speaker_align.realign(model, speaker_align.acoustic_features(samples), guess)
    assert new.words[0].start_s == pytest.approx(truth.words[0].start_s, abs=0.02)
    assert new.words[-1].end_s == pytest.approx(truth.words[-1].end_s, abs=0.02)


def test_training_keeps_every_word_at_its_known_time(trained):
    model, rng = trained
    samples, truth = made_recording(rng, ["bas", "me", "too"])
    features = speaker_align.acoustic_features(samples)
    units = speaker_align.known_units(shifted(truth, rng), truth, len(features))
    path = speaker_align._constrained_path(model, features, units)
    for index, word in enumerate(truth.words):
        rows = np.flatnonzero(np.isin(path // speaker_align.STATES,
                                      [k for k, unit in enumerate(units) if unit.word == index]))
        assert rows[0] == round(word.start_s * 100) and rows[-1] + 1 == round(word.end_s * 100)


def test_a_phone_in_a_context_never_seen_backs_off_to_the_phone_and_then_to_any_speech(trained):
    model, _ = trained
    rows = model.rows(["B-AA+S", "IY-AA+IY", "ZH"])
    names = [model.names[row] for row in rows]
    assert names[:3] == ["B-AA+S/0", "B-AA+S/1", "B-AA+S/2"]
    assert names[3:6] == ["AA/0", "AA/1", "AA/2"]
    assert names[6:] == ["*/0", "*/1", "*/2"]


def test_the_best_path_is_found_through_a_made_likelihood():
    loglik = np.full((9, 3), -10.0)
    loglik[:2, 0] = loglik[2:7, 1] = loglik[7:, 2] = 0.0
    path = speaker_align._viterbi(loglik, np.full(3, 0.5))
    assert path.tolist() == [0, 0, 1, 1, 1, 1, 1, 2, 2]


def test_a_long_recording_is_realigned_piece_by_piece_at_its_pauses(trained):
    model, rng = trained
    units = [speaker_align.Unit("SIL", -1, 0, 30), speaker_align.Unit("B", 0, 30, 40),
             speaker_align.Unit("SIL", -1, 40, 70), speaker_align.Unit("M", 1, 70, 80),
             speaker_align.Unit("SIL", -1, 80, 85), speaker_align.Unit("IY", 1, 85, 95),
             speaker_align.Unit("SIL", -1, 95, 120)]
    pieces = speaker_align._pieces(units)
    assert [[(u.phone, u.start, u.stop) for u in piece] for piece in pieces] == [
        [("SIL", 0, 30), ("B", 30, 40), ("SIL", 40, 55)],
        [("SIL", 55, 70), ("M", 70, 80), ("SIL", 80, 85), ("IY", 85, 95), ("SIL", 95, 120)]]


def test_the_model_is_written_and_read_back_the_same(trained, tmp_path):
    model, _ = trained
    speaker_align.write_speaker_model(tmp_path / "speaker.npz", model)
    back = speaker_align.read_speaker_model(tmp_path / "speaker.npz")
    assert back.names == model.names and np.array_equal(back.means, model.means)
    assert np.array_equal(back.stay, model.stay)


def made_corpus(folder, rng, count, fps=25):
    """A digitized corpus of ``count`` made-up takes with .align word timing, and a guessed alignment TextGrid
    (the truth shifted by up to 50 ms); returns the paths train_speaker_aligner reads and the takes."""
    sounds, guessed_words, guessed_phones, clips, takes, start_frame = [], [], [], [], [], 0
    for number, (samples, truth) in enumerate(sentences(rng, count)):
        frames = int(np.ceil(len(samples) / RATE * fps))
        samples = np.pad(samples, (0, round(frames / fps * RATE) - len(samples)), constant_values=0.001)
        offset_s = start_frame / fps
        guess = shifted(truth, rng)
        guessed_words += [Segment(w.start_s + offset_s, w.end_s + offset_s, w.label) for w in guess.words]
        guessed_phones += [Segment(p.start_s + offset_s, p.end_s + offset_s, p.label) for p in guess.phones]
        timing = folder / f"take{number:02d}.align"
        timing.write_text("".join(f"{round(w.start_s * 25000)} {round(w.end_s * 25000)} {w.label}\n"
                                  for w in truth.words))
        takes.append(Take(name=f"take{number:02d}", video=f"take{number:02d}.mpg", transcript=str(timing)))
        clips.append({"name": f"take{number:02d}", "start_frame": start_frame, "frame_count": frames})
        sounds.append(samples)
        start_frame += frames
    write_wav(folder / "audio.wav", np.concatenate(sounds), RATE)
    write_json(folder / "info.json", {"fps": fps, "frame_count": start_frame, "clips": clips})
    write_textgrid(folder / "alignment.TextGrid", Alignment(words=guessed_words, phones=guessed_phones,
                                                            duration_s=start_frame / fps))
    return folder / "audio.wav", takes, folder / "info.json", folder / "alignment.TextGrid"


def test_the_corpus_speaker_aligner_is_checked_on_takes_it_was_not_trained_on(tmp_path, caplog):
    caplog.set_level(logging.INFO, logger="talkmesh")
    rng = np.random.default_rng(5)
    speaker_align_path = tmp_path / "speaker.npz"
    train_speaker_aligner(*made_corpus(tmp_path, rng, 12), speaker_align_path)
    model = speaker_align.read_speaker_model(speaker_align_path)
    assert model.helps()
    before, after = model.validation  # measured: 0.375 -> 1.0 of the word boundaries within 40 ms
    assert after >= 0.9 and after > before + 0.3
    assert model.validation_metrics() == {"speaker_aligner_validation_pocketsphinx_within_40ms": before,
                                          "speaker_aligner_validation_within_40ms": after}
    assert "trained on the others: pocketsphinx" in caplog.text


def test_too_few_takes_to_check_it_leave_the_utterances_as_pocketsphinx_aligned_them(tmp_path, caplog):
    rng = np.random.default_rng(6)
    train_speaker_aligner(*made_corpus(tmp_path, rng, 4), tmp_path / "speaker.npz")
    assert "fewer than 10 takes" in caplog.text
    samples, truth = made_recording(rng, ["me", "soo"])
    write_wav(tmp_path / "utterance.wav", samples, RATE)
    guess = shifted(truth, rng)
    kept = speaker_align.realign_recording(tmp_path / "speaker.npz", tmp_path / "utterance.wav", guess)
    assert kept is guess and "keeping pocketsphinx's alignment" in caplog.text


def test_a_corpus_without_known_timing_cannot_train_a_speaker_aligner(tmp_path):
    rng = np.random.default_rng(7)
    audio, takes, info, textgrid = made_corpus(tmp_path, rng, 3)
    texts = [Take(name=take.name, video=take.video, text="bas me too soo") for take in takes]
    with pytest.raises(InputError, match=r"info\.json.*no take with a known word timing.*align\.corpus_speaker"):
        train_speaker_aligner(audio, texts, info, textgrid, tmp_path / "speaker.npz")
    assert not (tmp_path / "speaker.npz").exists()


def test_a_file_that_is_no_speaker_model_is_refused_with_the_fix(trained, tmp_path):
    model, _ = trained
    write_npz(tmp_path / "other.npz", {"weights": np.zeros(3)})
    with pytest.raises(InputError, match=r"other\.npz.*not a speaker model.*rule speaker_aligner"):
        speaker_align.read_speaker_model(tmp_path / "other.npz")
    arrays = model.to_arrays()
    arrays["stay"] = arrays["stay"][:-1]
    write_npz(tmp_path / "cut.npz", arrays)
    with pytest.raises(InputError, match=r"cut\.npz.*mismatched shapes.*train the speaker model again"):
        speaker_align.read_speaker_model(tmp_path / "cut.npz")


def test_a_take_whose_known_words_are_not_those_aligned_is_left_out(trained):
    _, rng = trained
    samples, truth = made_recording(rng, ["bas", "me"])
    other = Alignment(words=[Segment(0.3, 0.6, "bas"), Segment(0.6, 0.9, "too")], phones=[], duration_s=1.2)
    assert speaker_align.known_units(truth, other, 120) is None
    squeezed = Alignment(words=[Segment(0.3, 0.31, "bas"), truth.words[1]], phones=[], duration_s=1.2)
    assert speaker_align.known_units(truth, squeezed, 120) is None  # three phones cannot fit in one row


def test_on_his_own_takes_the_speaker_model_aligns_grid_s1_nearer_his_timing_than_pocketsphinx():
    """Trained on the preset's 50 training takes, measured on 20 takes of his outside the preset (neither its
    training nor its test sentences)."""
    grid = real_data("video", "grid_s1")
    names = sorted(path.stem for path in (grid / "video").glob("*.mpg"))
    takes, measured = [], []
    for index, name in enumerate(names[0::5] + names[3:103:5]):
        known = read_align(grid / "align" / f"{name}.align")
        samples, _ = read_audio(grid / "video" / f"{name}.mpg", sample_rate=RATE)
        aligned = align(grid / "video" / f"{name}.mpg", transcript=" ".join(w.label for w in known.words))
        features = speaker_align.acoustic_features(samples)
        if index < 50:
            units = speaker_align.known_units(aligned, known, len(features))
            if units is not None:
                takes.append((features, units))
        else:
            measured.append((features, aligned, known))
    model = speaker_align.train_speaker_model(takes)
    before = np.concatenate([boundary_errors_ms(aligned, known).words_ms for _, aligned, known in measured])
    after = np.concatenate([boundary_errors_ms(speaker_align.realign(model, features, aligned), known).words_ms
                            for features, aligned, known in measured])
    print(f"\nword boundaries within 40 ms: pocketsphinx {np.mean(before <= 40):.3f}, realigned "
          f"{np.mean(after <= 40):.3f} ({len(takes)} training takes)")
    assert np.mean(after <= 40) >= np.mean(before <= 40) + 0.03  # measured: 0.883 -> 0.933
