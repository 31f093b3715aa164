"""Stage measures: the mean-viseme baseline of the end-to-end lip vertex error."""
import numpy as np

from talkmesh.report import metrics


def test_mean_viseme_baseline_averages_the_corpus_frames_of_each_viseme():
    # corpus frames: two of /p/ and /b/ (viseme PP), one of /s/ (SS), one silent; meshes of 2 vertices
    corpus = np.array([[[0, 0, 0], [1, 0, 0]], [[2, 0, 0], [3, 0, 0]], [[10, 0, 0], [10, 0, 0]],
                       [[5, 5, 5], [5, 5, 5]]], float)
    phones = np.array(["P", "B", "S", "SIL"])
    predicted = metrics.mean_viseme_meshes(corpus, phones, np.array(["M", "Z", "SIL", "TH"]))
    np.testing.assert_allclose(predicted[0], [[1, 0, 0], [2, 0, 0]])  # /m/ is PP: the mean of /p/ and /b/
    np.testing.assert_allclose(predicted[1], corpus[2])                # /z/ is SS, like /s/
    np.testing.assert_allclose(predicted[2], corpus[3])
    np.testing.assert_allclose(predicted[3], corpus[3])                # TH never seen: the silent mean


def test_mesh_metrics_report_both_baselines_and_the_ratio_to_the_better():
    neutral = np.zeros((3, 3))
    neutral[:, 0] = [0, 5, 10]                                        # a face 10 wide
    truth = np.repeat(neutral[None], 4, axis=0)
    truth[:, 1, 1] = 1.0                                               # the lip vertex moved up by 1
    regions = {"lips": np.array([1]), "face": np.arange(3)}
    output = truth.copy()
    output[:, 1, 1] = 0.8
    visemes = truth.copy()
    visemes[:, 1, 1] = 0.5
    figures = metrics.mesh_metrics(output, truth, neutral, regions, visemes)
    assert np.isclose(figures["lip_vertex_error_percent"], 2.0)
    assert np.isclose(figures["neutral_baseline_lip_vertex_error_percent"], 10.0)
    assert np.isclose(figures["mean_viseme_baseline_lip_vertex_error_percent"], 5.0)
    assert np.isclose(figures["lip_vertex_error_over_better_baseline"], 0.4)


def test_a_summary_weights_each_clip_by_its_frames_and_takes_the_ratio_of_the_means():
    clips = [{"lip_vertex_error_percent": 1.0, "neutral_baseline_lip_vertex_error_percent": 4.0,
              "mean_viseme_baseline_lip_vertex_error_percent": 2.0, "lip_vertex_error_over_better_baseline": 0.5,
              "point_error_mean_px": 0.2, "frames": 1},
             {"lip_vertex_error_percent": 2.0, "neutral_baseline_lip_vertex_error_percent": 2.0,
              "mean_viseme_baseline_lip_vertex_error_percent": 6.0, "lip_vertex_error_over_better_baseline": 1.0,
              "point_error_mean_px": 0.6, "frames": 3}]
    assert metrics.track_figure_names(clips[0]) == ["point_error_mean_px"]
    names = metrics.mesh_figure_names(clips[0])
    assert "point_error_mean_px" not in names and "frames" not in names and len(names) == 4
    summary = metrics.summarize_clips(clips, names)
    assert summary["frames"] == 4
    assert np.isclose(summary["lip_vertex_error_percent"], (1.0 + 3 * 2.0) / 4)          # 1.75
    assert np.isclose(summary["neutral_baseline_lip_vertex_error_percent"], (4.0 + 3 * 2.0) / 4)  # 2.5
    assert np.isclose(summary["mean_viseme_baseline_lip_vertex_error_percent"], 5.0)
    assert np.isclose(summary["lip_vertex_error_over_better_baseline"], 1.75 / 2.5)  # not the mean ratio 0.875
    assert np.isclose(metrics.summarize_clips(clips, ["point_error_mean_px"])["point_error_mean_px"], 0.5)


def test_animation_metrics_compare_the_frames_both_have_and_track_only_given_points():
    neutral = np.zeros((3, 3))
    neutral[:, 0] = [0, 5, 10]                                        # a face 10 wide
    regions = {"lips": np.array([1]), "face": np.arange(3)}
    truth_vertices = np.repeat(neutral[None], 5, axis=0)
    truth_vertices[:, 1, 1] = 1.0
    truth = {"vertices": truth_vertices.astype(np.float32), "frame_phone": np.array(["P", "B", "S", "SIL", "P"]),
             "points": np.zeros((5, 48, 2))}
    truth["points"][:, :, 0] = np.arange(48)                           # the eye corners apart
    corpus = {"vertices": truth_vertices[:2] * [1.0, 0.5, 1.0], "frame_phone": np.array(["P", "SIL"])}
    meshes = truth_vertices[:4].copy()                                 # speech meshes: one frame fewer
    meshes[:, 1, 1] = 0.8
    figures = metrics.animation_metrics(meshes, truth, corpus, neutral, regions)
    assert figures["frames"] == 4 and np.isclose(figures["lip_vertex_error_percent"], 2.0)
    assert not any("point" in name for name in figures)
    tracked = metrics.animation_metrics(meshes, truth, corpus, neutral, regions, points=truth["points"] + 0.5)
    assert np.isclose(tracked["point_error_mean_px"], np.sqrt(0.5))
    assert {name: tracked[name] for name in figures} == figures
