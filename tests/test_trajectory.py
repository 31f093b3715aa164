"""Phoneme models, regularized trajectory synthesis and its training, on small made-up MMM trajectories."""
import logging

import numpy as np
import pytest

from talkmesh.core.errors import InputError
from talkmesh.mmm import phones as phone_labels
from talkmesh.mmm import trajectory

DIMENSIONS = 3
TARGETS = {"SIL": [0.0, 0.0, 0.0], "M": [-2.0, 0.5, 0.0], "AA": [3.0, 1.0, -1.0], "IY": [1.0, -2.0, 0.5],
           "UW": [0.5, 2.5, 1.0], "S": [1.0, -1.0, -0.5]}


def labels_of(phones_and_frames):
    return [phone for phone, frames in phones_and_frames for _ in range(frames)]


def smooth_corpus(seed=0, sentences=12):
    """Per-frame labels and trajectories: phone targets blended by a moving average (coarticulation) + noise."""
    rng = np.random.default_rng(seed)
    phones = [p for p in TARGETS if p != "SIL"]
    corpus = []
    for _ in range(sentences):
        sequence = [("SIL", 6)] + [(phones[i], int(rng.integers(2, 9))) for i in rng.integers(0, 5, 8)] + [("SIL", 6)]
        labels = labels_of(sequence)
        raw = np.array([TARGETS[label] for label in labels])
        kernel = np.ones(3) / 3
        smooth = np.stack([np.convolve(np.pad(raw[:, k], 1, mode="edge"), kernel, "valid")
                           for k in range(DIMENSIONS)], 1)
        corpus.append((labels, smooth + rng.normal(scale=0.05, size=smooth.shape)))
    return corpus


@pytest.fixture(scope="module")
def models():
    corpus = smooth_corpus()
    labels = np.concatenate([labels for labels, _ in corpus])
    parameters = np.concatenate([z for _, z in corpus])
    return trajectory.fit_phoneme_models(parameters, labels, smoothness=0.5, core_fraction=1.0, prior_frames=0)


def test_phoneme_models_are_the_sample_statistics_per_phone(models):
    assert set(models.phones) == set(TARGETS)
    index = models.phones.index("AA")
    np.testing.assert_allclose(models.means[index], TARGETS["AA"], atol=0.5)
    assert np.all(models.variances > 0)
    assert "bilabial" in models.class_names and "silence" in models.class_names


def test_trajectory_reaches_the_mean_of_long_phones_and_is_smooth(models):
    labels = labels_of([("SIL", 10), ("AA", 40), ("M", 40), ("SIL", 10)])
    y = trajectory.synthesize_trajectory(models, labels, smoothness=0.1)
    for phone, middle in (("AA", 30), ("M", 70)):
        mean, _, _ = models.lookup(phone)
        np.testing.assert_allclose(y[middle], mean, atol=0.05 * np.abs(mean).max() + 0.02)
    # smooth: no frame-to-frame jump anywhere near the size of the step between the targets
    step = np.abs(models.lookup("AA")[0] - models.lookup("M")[0]).max()
    assert np.abs(np.diff(y, axis=0)).max() < 0.5 * step
    # more smoothness, smoother
    stiff = trajectory.synthesize_trajectory(models, labels, smoothness=100.0)
    assert np.abs(np.diff(stiff, 2, axis=0)).max() < np.abs(np.diff(y, 2, axis=0)).max()


@pytest.mark.parametrize("order", [1, 2])
def test_banded_solve_equals_a_dense_solve(models, order):
    import dataclasses
    models = dataclasses.replace(models, order=order)
    labels = labels_of([("SIL", 3), ("S", 2), ("IY", 5), ("M", 1), ("UW", 7), ("SIL", 4)])
    y = trajectory.synthesize_trajectory(models, labels, smoothness=0.7)
    means, variances, _ = models.targets(labels)
    weights = 1.0 / phone_labels.durations(labels)
    for k in range(models.dimensions):
        matrix = trajectory.system_matrix(models, labels, k, smoothness=0.7)
        operator = trajectory.difference_operator(len(labels), order)
        np.testing.assert_allclose(matrix, np.diag(weights / variances[:, k]) + 0.7 * operator.T @ operator)
        dense = np.linalg.solve(matrix, weights / variances[:, k] * means[:, k])
        np.testing.assert_allclose(y[:, k], dense, rtol=1e-9, atol=1e-9)


def test_loss_gradients_match_finite_differences(models):
    corpus = smooth_corpus(seed=5, sentences=3)
    log_lam = np.log(0.8)
    log_variances = np.log(models.variances) + np.random.default_rng(1).normal(scale=0.3, size=models.variances.shape)
    loss, gradient_lam, gradient_variances = trajectory.trajectory_loss(models, corpus, log_lam, log_variances)
    step = 1e-5
    plus = trajectory.trajectory_loss(models, corpus, log_lam + step, log_variances, with_gradient=False)[0]
    minus = trajectory.trajectory_loss(models, corpus, log_lam - step, log_variances, with_gradient=False)[0]
    np.testing.assert_allclose(gradient_lam, (plus - minus) / (2 * step), rtol=1e-5)
    for p, k in ((0, 0), (models.phones.index("M"), 1), (models.phones.index("UW"), 2)):
        shifted = log_variances.copy()
        shifted[p, k] += step
        plus = trajectory.trajectory_loss(models, corpus, log_lam, shifted, with_gradient=False)[0]
        shifted[p, k] -= 2 * step
        minus = trajectory.trajectory_loss(models, corpus, log_lam, shifted, with_gradient=False)[0]
        np.testing.assert_allclose(gradient_variances[p, k], (plus - minus) / (2 * step), rtol=1e-4, atol=1e-9)


def test_training_lowers_the_error_on_held_out_sentences(models):
    tune = smooth_corpus(seed=7, sentences=6)
    test = smooth_corpus(seed=8, sentences=6)
    import dataclasses
    badly_set = dataclasses.replace(models, smoothness=50.0)
    for per_dimension in (True, False):
        trained, report = trajectory.train(badly_set, tune, validation=test, iterations=60,
                                           per_dimension=per_dimension)
        assert report["loss_after"] < report["loss_before"]
        assert report["validation_after"] < report["validation_before"]
        assert np.shape(trained.smoothness) == ((DIMENSIONS,) if per_dimension else ())
        assert np.all(np.asarray(trained.smoothness) < 50.0)


def test_per_dimension_smoothness_gradient_matches_finite_differences(models):
    corpus = smooth_corpus(seed=6, sentences=3)
    log_lam = np.log([0.3, 2.0, 0.05])
    loss, gradient, _ = trajectory.trajectory_loss(models, corpus, log_lam)
    assert gradient.shape == (DIMENSIONS,)
    step = 1e-5
    for k in range(DIMENSIONS):
        shifted = log_lam.copy()
        shifted[k] += step
        plus = trajectory.trajectory_loss(models, corpus, shifted, with_gradient=False)[0]
        shifted[k] -= 2 * step
        minus = trajectory.trajectory_loss(models, corpus, shifted, with_gradient=False)[0]
        np.testing.assert_allclose(gradient[k], (plus - minus) / (2 * step), rtol=1e-5, atol=1e-9)


def test_per_dimension_smoothness_solves_each_dimension_with_its_own(models):
    labels = labels_of([("SIL", 3), ("AA", 4), ("M", 2), ("IY", 5), ("SIL", 3)])
    lam = np.array([0.01, 1.0, 30.0])
    together = trajectory.synthesize_trajectory(models, labels, smoothness=lam)
    for k in range(DIMENSIONS):
        alone = trajectory.synthesize_trajectory(models, labels, smoothness=lam[k])
        np.testing.assert_allclose(together[:, k], alone[:, k], rtol=1e-12, atol=1e-12)


def test_unseen_phoneme_backs_off_to_its_class_with_a_log_message(models, caplog):
    labels = labels_of([("SIL", 4), ("B", 6), ("SIL", 4)])  # B never seen; M is its class (bilabial)
    with caplog.at_level(logging.WARNING, logger="talkmesh"):
        means, _, phone_index = models.targets(labels)
    assert "'B' was never seen in the corpus: using the model of class bilabial" in caplog.text
    np.testing.assert_allclose(means[6], models.class_means[models.class_names.index("bilabial")])
    assert phone_index[6] == -1
    with caplog.at_level(logging.WARNING, logger="talkmesh"):
        y = trajectory.synthesize_trajectory(models, labels)
    assert np.all(np.isfinite(y))


def test_phone_of_a_class_never_seen_falls_back_to_silence(models, caplog):
    with caplog.at_level(logging.WARNING, logger="talkmesh"):
        means, _, _ = models.targets(["SIL", "F", "F", "SIL"])  # labiodental: no class member in the corpus
    assert "'F' was never seen" in caplog.text and "SIL" in caplog.text
    np.testing.assert_allclose(means[1], models.lookup("SIL")[0])


def test_zero_length_utterance_is_an_input_error(models):
    with pytest.raises(InputError, match="zero length"):
        trajectory.synthesize_trajectory(models, [])
    with pytest.raises(InputError, match="zero length"):
        trajectory.viseme_lookup(models, np.zeros((4, DIMENSIONS)), [])


def test_one_frame_utterance_is_its_target(models):
    y = trajectory.synthesize_trajectory(models, ["AA"])
    np.testing.assert_allclose(y[0], models.lookup("AA")[0])


def test_viseme_lookup_takes_the_prototype_nearest_each_phone(models):
    prototypes = np.array([TARGETS["AA"], TARGETS["M"], [9.0, 9.0, 9.0]]) + 0.1
    labels = labels_of([("M", 3), ("AA", 2)])
    y = trajectory.viseme_lookup(models, prototypes, labels)
    np.testing.assert_allclose(y[:3], np.repeat(prototypes[1:2], 3, 0))
    np.testing.assert_allclose(y[3:], np.repeat(prototypes[0:1], 2, 0))


def test_models_round_trip_through_arrays(models):
    again = trajectory.PhonemeModels.from_arrays(models.to_arrays())
    assert again.phones == models.phones and again.order == models.order
    np.testing.assert_array_equal(again.variances, models.variances)
    import dataclasses
    per_dimension = dataclasses.replace(models, smoothness=np.array([0.1, 2.0, 3.0]))
    np.testing.assert_array_equal(trajectory.PhonemeModels.from_arrays(per_dimension.to_arrays()).smoothness,
                                  [0.1, 2.0, 3.0])


def test_utterance_ranges_split_the_corpus_at_long_silences():
    labels = labels_of([("SIL", 5), ("AA", 10), ("SIL", 12), ("M", 4), ("SIL", 3), ("IY", 6), ("SIL", 14)])
    ranges = phone_labels.utterance_ranges(labels, min_silence_frames=10)
    assert ranges == [(0, 21), (21, len(labels))]


def test_segment_cores_keep_the_middle_of_every_run():
    labels = labels_of([("SIL", 6), ("M", 1), ("AA", 3), ("IY", 9)])
    core = trajectory.segment_cores(labels, 0.34)
    assert np.flatnonzero(core).tolist() == [2, 3, 6, 8, 13, 14, 15]


def test_targets_from_segment_cores_are_not_pulled_by_the_transitions():
    corpus = smooth_corpus(seed=2, sentences=20)
    labels = np.concatenate([labels for labels, _ in corpus])
    parameters = np.concatenate([z for _, z in corpus])
    whole = trajectory.fit_phoneme_models(parameters, labels, core_fraction=1.0, prior_frames=0)
    cores = trajectory.fit_phoneme_models(parameters, labels, core_fraction=0.34, prior_frames=0)
    for phone in ("M", "AA"):
        error_whole = np.abs(whole.lookup(phone)[0] - TARGETS[phone]).max()
        error_cores = np.abs(cores.lookup(phone)[0] - TARGETS[phone]).max()
        assert error_cores < error_whole


def test_a_phone_seen_in_few_frames_leans_on_its_class():
    labels = ["SIL"] * 4 + ["M"] * 12 + ["P"] + ["SIL"] * 4
    parameters = np.zeros((len(labels), DIMENSIONS))
    parameters[4:16] = [-2.0, 0.5, 0.0]
    parameters[16] = [-1.0, 1.5, 0.0]  # one P frame, off the bilabial class
    alone = trajectory.fit_phoneme_models(parameters, labels, core_fraction=1.0, prior_frames=0)
    leaning = trajectory.fit_phoneme_models(parameters, labels, core_fraction=1.0, prior_frames=3)
    bilabial = leaning.class_means[leaning.class_names.index("bilabial")]
    p = leaning.phones.index("P")
    np.testing.assert_allclose(leaning.means[p], (parameters[16] + 3 * bilabial) / 4)
    assert np.all(leaning.variances[p] < alone.variances[p])  # one frame alone took the corpus's spread


def test_closure_weight_pulls_a_short_closure_onto_its_target(models):
    import dataclasses
    labels = labels_of([("SIL", 4), ("AA", 6), ("M", 2), ("AA", 6), ("SIL", 4)])
    target = models.lookup("M")[0]
    misses = []
    for weight in (1.0, 5.0):
        weighted = dataclasses.replace(models, closure_weight=weight)
        y = trajectory.synthesize_trajectory(weighted, labels, smoothness=2.0)
        misses.append(np.abs(y[10:12] - target).max())
    assert misses[1] < 0.7 * misses[0]
    # the gradients still hold with the weight
    weighted = dataclasses.replace(models, closure_weight=4.0)
    corpus = smooth_corpus(seed=9, sentences=2)
    log_variances = np.log(weighted.variances)
    _, _, gradient = trajectory.trajectory_loss(weighted, corpus, np.log(0.5), log_variances)
    p, step = weighted.phones.index("M"), 1e-5
    shifted = log_variances.copy()
    shifted[p, 0] += step
    plus = trajectory.trajectory_loss(weighted, corpus, np.log(0.5), shifted, with_gradient=False)[0]
    shifted[p, 0] -= 2 * step
    minus = trajectory.trajectory_loss(weighted, corpus, np.log(0.5), shifted, with_gradient=False)[0]
    np.testing.assert_allclose(gradient[p, 0], (plus - minus) / (2 * step), rtol=1e-4, atol=1e-9)


def test_held_closure_variances_only_tighten_in_training(models):
    tune = smooth_corpus(seed=7, sentences=6)
    closures = [index for index, phone in enumerate(models.phones) if phone in ("P", "B", "M")]
    others = [index for index in range(len(models.phones)) if index not in closures]
    assert closures and others
    free, _ = trajectory.train(models, tune, iterations=60)
    held, _ = trajectory.train(models, tune, iterations=60, hold_closure_variances=True)
    assert np.all(held.variances[closures] <= models.variances[closures] * (1 + 1e-9))
    # the test corpus is one where training loosens some closure variance freely; the other phones still train
    assert np.any(free.variances[closures] > models.variances[closures] * 1.01)
    assert not np.allclose(held.variances[others], models.variances[others])


def test_means_fitted_through_the_smoother_reproduce_sentences_better_than_sample_means():
    # strongly smoothed sentences with short phones: the sample means sit where the frames are, but the
    # synthesis at the trained smoothness falls short of them; targets fitted through it overshoot to compensate
    corpus = smooth_corpus(seed=3, sentences=16)
    train, held_out = corpus[:10], corpus[10:]
    labels = np.concatenate([labels for labels, _ in train])
    models = trajectory.fit_phoneme_models(np.concatenate([z for _, z in train]), labels, smoothness=2.0,
                                           core_fraction=1.0, prior_frames=0)
    fitted = trajectory.fit_means(models, train, pull=1.0)
    assert fitted.means.shape == models.means.shape
    loss = {name: trajectory.trajectory_loss(m, held_out, with_gradient=False)[0]
            for name, m in (("sample", models), ("fitted", fitted))}
    assert loss["fitted"] < 0.7 * loss["sample"], loss
    # the open vowel's target moves away from silence (overshoot), not towards it
    aa = models.phones.index("AA")
    assert np.abs(fitted.means[aa]).sum() > np.abs(models.means[aa]).sum()
    # a huge pull keeps the sample means
    np.testing.assert_allclose(trajectory.fit_means(models, train, pull=1e9).means, models.means, atol=1e-6)
    with pytest.raises(ValueError, match="positive"):
        trajectory.fit_means(models, train, pull=0.0)
    # the sample means travel along (through the npz too), and the viseme-lookup baseline keeps using them
    np.testing.assert_array_equal(fitted.sample_means, models.means)
    loaded = trajectory.PhonemeModels.from_arrays(fitted.to_arrays())
    np.testing.assert_array_equal(loaded.sample_means, models.means)
    assert trajectory.PhonemeModels.from_arrays(models.to_arrays()).sample_means is None
    prototypes = np.array([TARGETS[p] for p in TARGETS]) * 1.2
    sequence = labels_of([("SIL", 4), ("AA", 3), ("M", 2), ("IY", 3), ("SIL", 4)])
    np.testing.assert_array_equal(trajectory.viseme_lookup(loaded, prototypes, sequence),
                                  trajectory.viseme_lookup(models, prototypes, sequence))
