"""A real corpus's measures without truth: its alignment against the word timing its clips came with."""
import json

import pytest

from talkmesh.io.textgrid import Alignment, Segment, read_textgrid, write_textgrid
from talkmesh.report.corpus_metrics import known_alignment_metrics

KNOWN = [(0.50, 0.80, "bin"), (0.80, 1.10, "blue"), (1.10, 1.40, "now")]  # seconds from each clip's start


def corpus(tmp_path, shifts):
    """Two 2 s takes with .align timing; the corpus alignment is the known one with ``shifts`` (s) added to the
    boundaries of take 1 in order (start, end of each word)."""
    clips, words = [], []
    for number in range(2):
        align = tmp_path / f"clip{number}.align"
        align.write_text("0 12500 sil\n" + "".join(f"{round(a * 25000)} {round(b * 25000)} {w}\n" for a, b, w in KNOWN)
                         + "35000 50000 sil\n")
        clips.append({"name": f"clip{number}", "transcript": str(align), "start_frame": 50 * number,
                      "frame_count": 50})
        for index, (start, end, word) in enumerate(KNOWN):
            moved = shifts if number == 1 else [0.0] * 6
            words.append(Segment(2.0 * number + start + moved[2 * index], 2.0 * number + end + moved[2 * index + 1],
                                 word))
    info = tmp_path / "info.json"
    info.write_text(json.dumps({"fps": 25.0, "frame_count": 100, "clips": clips}))
    textgrid = tmp_path / "alignment.TextGrid"
    write_textgrid(textgrid, Alignment(words=words, phones=[], duration_s=4.0))
    return textgrid, info


def test_word_boundaries_are_measured_clip_by_clip_against_the_known_timing(tmp_path):
    # take 1: its first word starts 100 ms late, the boundary between the last two words is 30 ms early
    textgrid, info = corpus(tmp_path, [0.10, 0.0, 0.0, -0.03, -0.03, 0.0])
    figures = known_alignment_metrics(textgrid, info)
    assert figures["clips"] == 2 and figures["word_boundaries"] == 12
    assert figures["word_boundaries_within_40ms"] == pytest.approx(11 / 12)
    assert figures["inner_word_boundaries_within_40ms"] == 1.0  # the late onset is a clip's first boundary
    assert figures["word_boundary_error_max_ms"] == pytest.approx(100, abs=1e-6)
    assert figures["worst_clip"] == 1


def test_a_corpus_without_known_timing_cannot_be_measured(tmp_path):
    textgrid, info = corpus(tmp_path, [0.0] * 6)
    data = json.loads(info.read_text())
    for clip in data["clips"]:
        clip["transcript"] = None
    info.write_text(json.dumps(data))
    with pytest.raises(ValueError, match="no clip has a .align transcript"):
        known_alignment_metrics(textgrid, info)


def test_an_utterance_with_a_known_word_timing_has_its_alignment_measured_and_its_words_read_from_it(tmp_path):
    from talkmesh.corpus.takes import transcript_arguments
    from talkmesh.report.corpus_metrics import utterance_alignment_metrics

    textgrid, _ = corpus(tmp_path, [0.0] * 6)  # take 0's words are the known timing; take 1's lie 2 s later
    words = read_textgrid(textgrid).words[:3]
    # the boundary between "blue" and "now" lies 50 ms late
    words[1] = Segment(words[1].start_s, words[1].end_s + 0.05, words[1].label)
    words[2] = Segment(words[2].start_s + 0.05, words[2].end_s, words[2].label)
    write_textgrid(textgrid, Alignment(words=words, phones=[], duration_s=2.0))
    figures = utterance_alignment_metrics(textgrid, tmp_path / "clip0.align")
    assert figures["alignment_word_boundaries"] == 6
    assert figures["alignment_word_boundaries_within_40ms"] == pytest.approx(4 / 6)  # blue's end, now's start
    assert figures["alignment_word_boundary_error_max_ms"] == pytest.approx(50, abs=1e-6)
    # the aligner is given the words only, never the timing
    assert transcript_arguments(tmp_path / "clip0.align") == {"transcript": "bin blue now"}
