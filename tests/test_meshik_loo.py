"""The leave-one-out and noise-study machinery of benchmarks/meshik_loo.py, on a small synthetic sheet."""
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from helpers.meshes import EXAMPLES, FACES, HANDLES, VERTICES  # noqa: E402

from benchmarks.meshik_loo import Case, leave_one_out, lip_ratios, noise_study, per_expression_lip_ratios, summarize  # noqa: E402

# Shape names the studio's speech model drives, so that noise_study's animation moves the sheet.
NAMES = ("neutral", "jawOpen", "mouthFunnel", "mouthStretch_L", "mouthSmile_L")
LIPS = np.flatnonzero((np.abs(VERTICES[:, 0] - 0.9) < 0.2) & (np.abs(VERTICES[:, 1] - 0.5) < 0.3))


@pytest.fixture(scope="module")
def case():
    # The last example is a blend of two others, so holding it out leaves it inside the linear span.
    mix = VERTICES + 0.6 * (EXAMPLES[2] - VERTICES) + 0.5 * (EXAMPLES[3] - VERTICES)
    return Case("sheet", NAMES, np.stack(EXAMPLES + [mix]), FACES, HANDLES, 0, LIPS, 1.2)


def test_leave_one_out_recovers_an_example_inside_the_span_of_the_others(case):
    rows = leave_one_out(case, heldout=[4], regularization=1e-8)
    row = rows["mouthSmile_L"]
    assert set(row) == {f"{method}_{label}" for method in ("linear", "nonlinear", "harmonic", "linear_blend")
                        for label in ("3d", "xy")}
    assert row["linear_3d"]["mean"] < 1e-3           # % of the width: exact up to the tiny ridge
    assert row["linear_blend_3d"]["mean"] < 1e-3
    assert row["harmonic_3d"]["lip"] > 20 * row["linear_3d"]["lip"]
    assert row["nonlinear_3d"]["lip"] < 0.5 * row["harmonic_3d"]["lip"]
    for figures in row.values():
        assert figures["mean"] <= figures["lip_max"] or figures["lip"] <= figures["lip_max"]


def test_summary_averages_over_held_out_expressions_and_ratios_compare_with_harmonic(case):
    rows = leave_one_out(case, spaces=("linear",), columns=(3,), heldout=[3, 4])
    summary = summarize(rows)
    assert summary["linear_3d"]["lip"] == pytest.approx(np.mean([row["linear_3d"]["lip"] for row in rows.values()]))
    ratios = lip_ratios(summary)
    assert set(ratios) == {"linear_3d"}
    assert ratios["linear_3d"] == pytest.approx(summary["harmonic_3d"]["lip"] / summary["linear_3d"]["lip"])
    per_expression = per_expression_lip_ratios(rows)
    assert set(per_expression) == {"linear_3d"}
    harmonic = np.array([rows[name]["harmonic_3d"]["lip"] for name in ("mouthSmile_L", "mouthStretch_L")])
    solved = np.array([rows[name]["linear_3d"]["lip"] for name in ("mouthSmile_L", "mouthStretch_L")])
    figures = per_expression["linear_3d"]
    assert figures["ratio_of_medians"] == pytest.approx(np.median(harmonic) / np.median(solved))
    assert figures["median_of_ratios"] == pytest.approx(np.median(harmonic / solved))
    assert figures["share_at_least_2x"] == np.mean(harmonic >= 2 * solved)


def test_noise_study_error_grows_with_the_noise_and_soft_handles_follow_it_less(case):
    blendshapes = Case("sheet", NAMES[:4], case.examples[:4], FACES, HANDLES, 0, LIPS, 1.2)
    results = noise_study(blendshapes, sigmas_cm=(0.0, 0.02), constraint_weights=(None, 0.1), spaces=("linear",),
                          frames=32)
    hard, soft = results["linear_hard"], results["linear_soft_0.1"]
    assert hard["0.0"]["lip_vertex_error"] < hard["0.02"]["lip_vertex_error"]
    assert soft["0.02"]["lip_vertex_error"] < hard["0.02"]["lip_vertex_error"]
    assert results["harmonic"]["0.0"]["lip_vertex_error"] > hard["0.0"]["lip_vertex_error"]
    assert results["neutral"]["any"]["lip_vertex_error"] > 0
