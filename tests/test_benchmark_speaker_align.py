"""The speaker-aligner benchmark's measure: word boundary errors by kind (a sentence's first start, last end, the
boundaries between)."""
import numpy as np
import pytest

from benchmarks.speaker_align import boundary_kinds, summarize
from talkmesh.io.textgrid import Alignment, Segment


def words(*spans):
    return Alignment(words=[Segment(a, b, f"w{i}") for i, (a, b) in enumerate(spans)], phones=[], duration_s=2.0)


def test_boundaries_are_split_into_first_start_last_end_and_the_ones_between():
    truth = words((0.20, 0.50), (0.50, 0.90), (1.00, 1.40))
    estimated = words((0.30, 0.51), (0.51, 0.90), (1.00, 1.35))
    kinds = boundary_kinds(estimated, truth)
    np.testing.assert_allclose(kinds["first_start"], [100.0])
    np.testing.assert_allclose(kinds["last_end"], [50.0])
    np.testing.assert_allclose(np.sort(kinds["inner"]), [0.0, 0.0, 10.0, 10.0])
    figures = summarize([kinds])
    assert figures["word_boundaries"] == 6
    assert figures["word_boundaries_within_40ms"] == pytest.approx(4 / 6)
    assert figures["first_start_within_40ms"] == 0.0 and figures["inner_within_40ms"] == 1.0
    assert figures["word_boundary_error_mean_ms"] == pytest.approx(170 / 6)


def test_a_take_whose_words_do_not_match_gives_no_boundaries():
    kinds = boundary_kinds(words((0.2, 0.5)), words((0.2, 0.5), (0.6, 0.9)))
    assert all(len(errors) == 0 for errors in kinds.values())
