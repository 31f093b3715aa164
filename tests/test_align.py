"""Forced alignment against espeak-ng speech of known timing, bad inputs, and the real clips."""
import csv
import dataclasses
import logging

import numpy as np
import pytest
import scipy.signal
import soundfile
from conftest import real_data

from talkmesh.core.errors import InputError
from talkmesh.corpus.align import PHONES, align, boundary_errors_ms, normalize_transcript
from talkmesh.io.textgrid import Alignment, Segment, write_textgrid

# Harvard sentences (IEEE 1969), public domain: a phonetically balanced test corpus.
SENTENCES = [
    "The birch canoe slid on the smooth planks.", "Glue the sheet to the dark blue background.",
    "It's easy to tell the depth of a well.", "These days a chicken leg is a rare dish.",
    "Rice is often served in round bowls.", "The juice of lemons makes fine punch.",
    "The box was thrown beside the parked truck.", "The hogs were fed chopped corn and garbage.",
    "Four hours of steady work faced us.", "A large size in stockings is hard to sell.",
    "The boy was there when the sun rose.", "A rod is used to catch pink salmon.",
    "The source of the huge river is the clear spring.", "Kick the ball straight and follow through.",
    "Help the woman get back to her feet.", "A pot of tea helps to pass the evening.",
    "Smoky fires lack flame and heat.", "The soft cushion broke the man's fall.",
    "The salt breeze came across from the sea.", "The girl at the booth sold fifty bonds.",
    "The small pup gnawed a hole in the sock.", "The fish twisted and turned on the bent hook.",
    "Press the pants and sew a button on the vest.", "The swan dive was far short of perfect.",
    "The beauty of the view stunned the young boy.", "Two blue fish swam in the tank.",
    "Her purse was full of useless trash.", "The colt reared and threw the tall rider.",
    "It snowed, rained, and hailed the same morning.", "Read verse out loud for pleasure.",
]

def speak(sentences, pause_s=0.4):
    """espeak-ng speech of sentences separated by pauses, and its timing.

    Returns
    -------
    audio : (n,) float32 at 22050 Hz
    truth : Alignment
        espeak's word and ARPAbet phone timing (stops start at their closure, see talkmesh.corpus.espeak). Words
        espeak speaks as one (``"of a"``) stay one segment, which no aligned word matches.
    """
    from talkmesh.corpus import espeak

    pieces, words, phones, offset_s = [], [], [], 0.0
    for sentence in sentences:
        utterance = espeak.synthesize(sentence)
        words += [Segment(offset_s + start, offset_s + end, " ".join(normalize_transcript(text)))
                  for start, end, text in utterance.words]
        phones += [Segment(offset_s + start, offset_s + end, phone)
                   for start, end, phone in utterance.arpabet() if phone != "SIL"]
        pause = np.zeros(round(pause_s * utterance.sample_rate), dtype=np.float32)
        pieces += [utterance.audio, pause]
        offset_s += (len(utterance.audio) + len(pause)) / utterance.sample_rate
    audio = np.concatenate(pieces)
    truth = Alignment(words=words, phones=phones, duration_s=len(audio) / espeak.SAMPLE_RATE)
    return audio, truth


def write_audio(path, audio, rate=22050, channels=1):
    soundfile.write(path, np.repeat(audio[:, None], channels, axis=1), rate, subtype="PCM_16")
    return path


def assert_well_formed(alignment):
    for tier in (alignment.words, alignment.phones):
        assert tier
        assert all(0 <= segment.start_s < segment.end_s <= alignment.duration_s for segment in tier)
        assert all(first.end_s <= second.start_s + 1e-9 for first, second in zip(tier, tier[1:]))
    assert {phone.label for phone in alignment.phones} <= PHONES


@pytest.fixture(scope="module")
def short_speech(tmp_path_factory):
    audio, truth = speak(SENTENCES[:3])
    return write_audio(tmp_path_factory.mktemp("speech") / "short.wav", audio), audio, truth


def test_long_speech_matches_espeak_timing(tmp_path, caplog):
    audio, truth = speak(SENTENCES)
    assert truth.duration_s > 80
    path = write_audio(tmp_path / "long.wav", audio)
    caplog.set_level(logging.INFO, logger="talkmesh")
    estimated = align(path, " ".join(SENTENCES))
    assert "piece 2/" in caplog.text  # long audio is aligned piece by piece
    assert_well_formed(estimated)
    assert [word.label for word in estimated.words] == normalize_transcript(" ".join(SENTENCES))
    metrics = boundary_errors_ms(estimated, truth).metrics()
    assert metrics["word_boundaries_within_40ms"] >= 0.95
    assert metrics["word_boundary_error_median_ms"] <= 15
    assert metrics["phone_boundary_error_median_ms"] <= 15


def test_stereo_44k_input_gives_the_same_timing(tmp_path, short_speech):
    _, audio, truth = short_speech
    stereo = scipy.signal.resample_poly(audio, 2, 1).astype(np.float32)
    estimated = align(write_audio(tmp_path / "stereo.wav", stereo, rate=44100, channels=2), " ".join(SENTENCES[:3]))
    assert boundary_errors_ms(estimated, truth).metrics()["word_boundaries_within_40ms"] >= 0.9


def test_word_missing_from_dictionary_is_pronounced_by_espeak(tmp_path, caplog):
    sentence = "The zorblat glimmered over the quiet harbor."
    audio, truth = speak([sentence])
    caplog.set_level(logging.INFO, logger="talkmesh")
    estimated = align(write_audio(tmp_path / "oov.wav", audio), sentence)
    assert "zorblat" in caplog.text and "espeak" in caplog.text
    assert [word.label for word in estimated.words] == normalize_transcript(sentence)
    zorblat_ms = boundary_errors_ms(estimated, truth).words_ms[2:4]
    assert np.all(zorblat_ms <= 40)


def test_transcript_of_only_unknown_words_is_aligned(tmp_path, caplog):
    sentence = "Zorblat flimwick trazzle"
    audio, truth = speak([sentence])
    caplog.set_level(logging.INFO, logger="talkmesh")
    estimated = align(write_audio(tmp_path / "oov_only.wav", audio), sentence)
    assert "3 words not in the pronunciation dictionary" in caplog.text
    assert [word.label for word in estimated.words] == normalize_transcript(sentence)
    errors_ms = boundary_errors_ms(estimated, truth).words_ms
    assert np.median(errors_ms) <= 20 and errors_ms.max() <= 50  # the last, into silence, is the loosest


def test_no_transcript_recognizes_words_and_warns(tmp_path, caplog):
    audio, _ = speak(SENTENCES[:1])
    estimated = align(write_audio(tmp_path / "unknown_words.wav", audio))
    assert any(record.levelno == logging.WARNING and "no transcript" in record.message for record in caplog.records)
    assert_well_formed(estimated)


def test_textgrid_is_used_instead_of_aligning(tmp_path, short_speech):
    path, _, truth = short_speech
    textgrid = tmp_path / "given.TextGrid"
    write_textgrid(textgrid, truth)
    assert align(path, textgrid=textgrid) == truth


def test_textgrid_of_another_length_is_an_error(tmp_path, short_speech):
    path, _, truth = short_speech
    textgrid = tmp_path / "other.TextGrid"
    write_textgrid(textgrid, dataclasses.replace(truth, duration_s=truth.duration_s + 5))
    with pytest.raises(InputError, match="made for this recording"):
        align(path, textgrid=textgrid)


@pytest.mark.parametrize("transcript", ["", "  ... !? \n", "— – ''"])
def test_empty_transcript_is_an_error(short_speech, transcript):
    with pytest.raises(InputError, match="has no words"):
        align(short_speech[0], transcript)


def test_non_utf8_transcript_file_is_an_error(tmp_path, short_speech):
    transcript = tmp_path / "latin1.txt"
    transcript.write_bytes("The café is open.".encode("latin-1"))
    with pytest.raises(InputError) as error:
        align(short_speech[0], transcript)
    assert str(transcript) in str(error.value) and "UTF-8" in str(error.value) and error.value.fix


def test_transcript_file_is_read(tmp_path, short_speech):
    path, _, truth = short_speech
    transcript = tmp_path / "words.txt"
    transcript.write_text("\n".join(SENTENCES[:3]), encoding="utf-8")
    assert [word.label for word in align(path, transcript).words] == normalize_transcript(" ".join(SENTENCES[:3]))


def test_silent_audio_is_an_error(tmp_path):
    path = write_audio(tmp_path / "silence.wav", np.zeros(22050 * 2, dtype=np.float32))
    with pytest.raises(InputError, match="silent"):
        align(path, "hello world")


def test_transcript_that_cannot_fit_the_audio_is_an_error(tmp_path):
    audio, _ = speak(["Hello."], pause_s=0.0)
    with pytest.raises(InputError, match="could not be aligned"):
        align(write_audio(tmp_path / "hello.wav", audio), " ".join(SENTENCES[:4]))


def test_normalize_transcript_keeps_apostrophes_and_drops_punctuation():
    assert normalize_transcript("Don\u2019t STOP\u2014it's 13 o'clock, 'Bob'!\nWell-known.") == [
        "don't", "stop", "it's", "13", "o'clock", "bob", "well", "known"]


def test_boundary_errors_pair_words_by_index_and_phones_by_edit_distance():
    truth = Alignment(words=[Segment(0.0, 0.3, "a"), Segment(0.3, 0.6, "b")],
                      phones=[Segment(0.0, 0.1, "AH"), Segment(0.1, 0.3, "B"), Segment(0.3, 0.6, "IY")],
                      duration_s=1.0)
    estimated = Alignment(words=[Segment(0.01, 0.3, "A"), Segment(0.3, 0.65, "b")],
                          phones=[Segment(0.0, 0.05, "HH"), Segment(0.05, 0.1, "AH"), Segment(0.1, 0.32, "B"),
                                  Segment(0.32, 0.6, "IY")], duration_s=1.0)
    errors = boundary_errors_ms(estimated, truth)
    np.testing.assert_allclose(errors.words_ms, [10, 0, 0, 50], atol=1e-9)
    np.testing.assert_allclose(errors.phones_ms, [50, 0, 0, 20, 20, 0], atol=1e-9)
    metrics = errors.metrics()
    assert metrics["word_boundaries_within_40ms"] == 0.75
    assert metrics["phone_boundary_error_median_ms"] == pytest.approx(10)


def test_a_boundary_exactly_40_ms_off_is_within_40_ms_whatever_its_binary_rounding():
    truth = Alignment(words=[Segment(0.29, 0.71, "set")], phones=[], duration_s=1.0)
    estimated = Alignment(words=[Segment(0.33, 0.75, "set")], phones=[], duration_s=1.0)
    assert abs(0.75 - 0.71) * 1000.0 > 40.0  # what the subtraction gives before rounding
    errors = boundary_errors_ms(estimated, truth)
    np.testing.assert_array_equal(errors.words_ms, [40.0, 40.0])
    assert errors.metrics()["word_boundaries_within_40ms"] == 1.0
    late = Alignment(words=[Segment(0.34, 0.76, "set")], phones=[], duration_s=1.0)
    assert boundary_errors_ms(late, truth).metrics()["word_boundaries_within_40ms"] == 0.0


def transcripts(relative_folder):
    """Rows ``(file, transcript)`` of a TRANSCRIPTS.tsv, read when the test runs."""
    with open(real_data(relative_folder, "TRANSCRIPTS.tsv"), encoding="utf-8") as table:
        rows = list(csv.reader(table, delimiter="\t"))
    header = rows[0]
    return [(row[0], row[header.index("transcript") if "transcript" in header else 1]) for row in rows[1:]]


@pytest.mark.data
@pytest.mark.parametrize("relative_folder", ["speech", "video/grid"])
def test_every_real_clip_aligns(relative_folder):
    clips = transcripts(relative_folder)
    assert clips
    for file, transcript in clips:
        alignment = align(real_data(relative_folder, file), transcript)
        assert_well_formed(alignment)
        assert [word.label for word in alignment.words] == normalize_transcript(transcript), file
