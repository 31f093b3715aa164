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
