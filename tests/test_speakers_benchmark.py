"""The gathering of benchmarks/speakers.py (the seed matrix) on small fake run folders; no workflow runs."""
import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks import speakers
from benchmarks.speakers import HIGHER, LOWER, NEAR_ZERO, direction_rule, gather, read_cell, table


def write_metrics(folder, **files):
    metrics = folder / "results" / "metrics"
    metrics.mkdir(parents=True)
    for name, figures in files.items():
        (metrics / f"{name}.json").write_text(json.dumps(figures))


@pytest.fixture
def cells(tmp_path):
    write_metrics(tmp_path / "seed1_45",
                  speech_video={"frames": 300, "trajectory_mouth_psnr_db": 26.0, "trajectory_lag_frames": -2.0,
                                "trajectory_closures_closed_fraction": 0.28, "note": "text is not a figure"},
                  track={"point_error_mean_px": 0.30, "drift_px_per_100_frames": 0.01, "per_frame": [1, 2]})
    write_metrics(tmp_path / "seed2_45",
                  speech_video={"frames": 200, "trajectory_mouth_psnr_db": 24.0, "trajectory_lag_frames": 1.0,
                                "trajectory_closures_closed_fraction": 0.90},
                  track={"point_error_mean_px": 0.50, "drift_px_per_100_frames": -0.04})
    write_metrics(tmp_path / "seed3_90", meshik={"nested": {"lip_vertex_error_percent": 0.6}, "new_measure": 3.0})
    return {name: read_cell(tmp_path / name) for name in ("seed1_45", "seed2_45", "seed3_90")}


def test_read_cell_keeps_every_number_under_its_file_name(cells):
    assert cells["seed1_45"] == {"speech_video.frames": 300.0, "speech_video.trajectory_mouth_psnr_db": 26.0,
                                 "speech_video.trajectory_lag_frames": -2.0,
                                 "speech_video.trajectory_closures_closed_fraction": 0.28,
                                 "track.point_error_mean_px": 0.30, "track.drift_px_per_100_frames": 0.01}
    assert cells["seed3_90"] == {"meshik.nested.lip_vertex_error_percent": 0.6, "meshik.new_measure": 3.0}


def test_read_cell_of_a_folder_not_yet_run_is_empty(tmp_path):
    assert read_cell(tmp_path / "seed4_45") == {}


def test_worst_cell_is_the_bad_direction_of_each_figure(cells):
    figures, unknown = gather(cells)
    psnr = figures["speech_video.trajectory_mouth_psnr_db"]
    assert (psnr["direction"], psnr["worst_cell"], psnr["worst"], psnr["cells"]) == (HIGHER, "seed2_45", 24.0, 2)
    assert psnr["mean"] == pytest.approx(25.0)
    closures = figures["speech_video.trajectory_closures_closed_fraction"]
    assert (closures["worst_cell"], closures["worst"]) == ("seed1_45", 0.28)
    error = figures["track.point_error_mean_px"]
    assert (error["direction"], error["worst_cell"], error["mean"]) == (LOWER, "seed2_45", pytest.approx(0.40))
    lag = figures["speech_video.trajectory_lag_frames"]  # -2 is worse than +1: closest to zero is best
    assert (lag["direction"], lag["worst_cell"], lag["worst"]) == (NEAR_ZERO, "seed1_45", -2.0)
    drift = figures["track.drift_px_per_100_frames"]
    assert (drift["direction"], drift["worst_cell"]) == (NEAR_ZERO, "seed2_45")
    frames = figures["speech_video.frames"]
    assert (frames["direction"], frames["worst_cell"], frames["mean"]) == (None, None, 250.0)
    assert figures["meshik.nested.lip_vertex_error_percent"]["worst_cell"] == "seed3_90"
    assert unknown == ["meshik.new_measure"]


def test_every_figure_of_the_default_run_has_a_direction_rule():
    names = ["align.word_boundaries_within_40ms", "align.word_boundaries", "flow.mouth_width_px",
             "mmm.trained_smoothness_median", "mmm.test_frames", "mmm.trajectory_test_nrmse_trained",
             "speech.lip_vertex_error_over_better_baseline", "speech_video.trajectory_lag_frames_max_abs",
             "speech_video.viseme_lookup_mouth_ssim", "stabilize.analysis_width", "track.point_error_mean_percent_iod",
             "speech_video.closure_threshold_px", "speech_video.true_open_gap_px"]
    assert [direction_rule(name)[1] for name in names] == [HIGHER, None, None, None, None, LOWER, LOWER, NEAR_ZERO,
                                                             HIGHER, None, LOWER, None, None]


def test_table_has_a_row_per_figure_and_marks_missing_cells(cells):
    figures, _ = gather(cells)
    lines = table(cells, figures).splitlines()
    assert len(lines) == 2 + len(figures)
    row = next(line for line in lines if line.startswith("| speech_video.trajectory_mouth_psnr_db "))
    assert row.split(" | ")[2:6] == ["26", "24", "–", "25"]
    assert row.endswith("| 24 (seed2_45) |")


def test_cells_option_refuses_seed_zero_and_bad_items():
    assert speakers.parse_cells("1:45, 2:90") == [(1, 45), (2, 90)]
    assert speakers.cell_name(*speakers.parse_cells("3:22.5")[0]) == "seed3_22.5"
    for text in ("0:45", "1-45", "x:45"):
        with pytest.raises(SystemExit):
            speakers.parse_cells(text)


def test_a_finished_cell_is_not_run_again(tmp_path, monkeypatch):
    (tmp_path / "seed1_45").mkdir()
    (tmp_path / "seed1_45" / "finished.json").write_text("{}")
    started = []
    monkeypatch.setattr(speakers, "start_cell", lambda *args: started.append(args))
    assert speakers.run_cells(tmp_path, [(1, 45)], jobs=1, cores=2) == {}
    assert started == []
