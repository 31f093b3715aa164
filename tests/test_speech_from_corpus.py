"""Speech meshes learnt from the corpus's own animation: a phone trajectory model over MeshIK's example weights,
trained on the corpus frames' weights, synthesized for new phones and blended into meshes."""
import numpy as np
import pytest
from helpers.meshes import prepared_rig
from helpers.phone_corpus import smoothed_phone_corpus

from talkmesh.core.errors import InputError
from talkmesh.core.features import INNER_LIP_LOWER_MIDDLE
from talkmesh.core.settings import TrajectorySettings
from talkmesh.io.ply import read_ply
from talkmesh.io.records import read_npz
from talkmesh.io.textgrid import read_frame_labels
from talkmesh.meshik.animate import blend_examples
from talkmesh.meshik.speech import (
    blend_meshes,
    read_speech_model,
    speech_weights,
    synthesize_weights,
    upper_face_examples,
    with_background_upper_face,
    write_blended_meshes,
)
from talkmesh.mmm import phones, synthesis
from talkmesh.mmm.closures import HoldingClosures, hold_weights

# example weights of each phone's pose over four examples (0 is the neutral): what the corpus animation shows
TARGETS = {"SIL": [1.0, 0.0, 0.0, 0.0], "M": [0.6, 0.4, 0.0, 0.0], "AA": [0.1, 0.0, 0.9, 0.0],
           "IY": [0.5, 0.0, 0.2, 0.3], "UW": [0.3, 0.2, 0.0, 0.5]}


def write_labels(path, labels):
    rows = ["frame\ttime_s\tphone"] + [f"{i}\t{i / 29.97:.6f}\t{label}" for i, label in enumerate(labels)]
    path.write_text("\n".join(rows) + "\n")


def corpus(seed=0, sentences=15):
    """Frame phones and example weights: targets blended by a 3-frame moving average (coarticulation) + noise,
    sentences apart by 12 silent frames."""
    return smoothed_phone_corpus(TARGETS, seed, sentences, noise=0.01)


def trained_models(folder):
    return read_speech_model(read_npz(folder / "model.npz"), folder / "model.npz")


@pytest.fixture()
def trained(tmp_path):
    labels, weights = corpus()
    write_labels(tmp_path / "corpus_phones.tsv", labels)
    np.savez(tmp_path / "weights.npz", weights=weights)
    figures = synthesis.train_weights(tmp_path / "weights.npz", tmp_path / "corpus_phones.tsv", tmp_path / "model.npz")
    return tmp_path, figures


def test_weights_synthesized_from_phones_reach_each_long_phone_s_pose(trained):
    folder, figures = trained
    assert figures["trajectory_test_nrmse_trained"] <= figures["trajectory_test_nrmse_untrained"]
    phones = [("SIL", 6), ("AA", 12), ("M", 10), ("UW", 12), ("SIL", 6)]
    write_labels(folder / "utterance.tsv", [phone for phone, frames in phones for _ in range(frames)])
    weights = synthesize_weights(trained_models(folder), read_frame_labels(folder / "utterance.tsv"), 4)
    assert weights.shape == (46, 4)
    start = 0
    for phone, frames in phones:
        middle = weights[start + frames // 2]
        assert np.abs(middle - TARGETS[phone]).max() < 0.08, (phone, middle)  # measured at most 0.021
        start += frames


def test_blended_meshes_are_the_examples_weighted_one_file_per_frame(tmp_path):
    rng = np.random.default_rng(1)
    vertices = rng.normal(size=(4, 5, 3))
    prepared = {"vertices": vertices, "faces": np.array([[0, 1, 2], [2, 3, 4]]), "reference": 0}
    weights = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.4, 0.3, 0.2, 0.1]])
    written = write_blended_meshes(prepared, weights, tmp_path / "meshes")
    meshes = [read_ply(path)[0] for path in sorted((tmp_path / "meshes").glob("*.ply"))]
    np.testing.assert_array_equal(written, blend_meshes(prepared, weights))
    np.testing.assert_allclose(written[2], blend_examples(vertices[0], vertices - vertices[0], weights[2]),
                               rtol=0, atol=1e-12)  # all frames in one product, as one frame's blend
    assert len(meshes) == 3
    np.testing.assert_allclose(meshes[0], vertices[0], atol=1e-6)
    np.testing.assert_allclose(meshes[1], vertices[2], atol=1e-6)
    expected = vertices[0] + sum(w * (vertices[k] - vertices[0]) for k, w in enumerate(weights[2]) if k)
    np.testing.assert_allclose(meshes[2], expected, atol=1e-6)
    np.testing.assert_allclose(blend_examples(vertices[0], vertices - vertices[0], weights[2]), expected)


def test_the_speech_path_holds_the_corpus_animation_s_closed_lips_when_a_regression_is_kept(tmp_path):
    labels, weights = corpus()
    write_labels(tmp_path / "corpus_phones.tsv", labels)
    np.savez(tmp_path / "weights.npz", weights=weights)
    points = np.zeros((len(labels), 48, 2))
    points[:, INNER_LIP_LOWER_MIDDLE, 1] = 4.0 - 3 * weights[:, 1]  # the tracked lips close with example 1
    np.savez(tmp_path / "track.npz", points=points)
    settings = TrajectorySettings(model="phone_window", iterations=5)
    synthesis.train_weights(tmp_path / "weights.npz", tmp_path / "corpus_phones.tsv", tmp_path / "model.npz",
                            settings=settings, track_path=tmp_path / "track.npz")
    model = trained_models(tmp_path)
    assert isinstance(model, HoldingClosures)
    utterance = np.array(["SIL"] * 6 + ["AA"] * 8 + ["M"] * 3 + ["AA"] * 8 + ["SIL"] * 6)
    held = synthesize_weights(model, utterance, 4)
    np.testing.assert_allclose(held[hold_weights(utterance, 29.97, model.span_s) == 1], model.target[None]
                               .repeat(2, axis=0))
    np.savez(tmp_path / "track.npz", points=points[:-3])
    with pytest.raises(InputError, match=r"track\.npz.*frames.*track the corpus again"):
        synthesis.train_weights(tmp_path / "weights.npz", tmp_path / "corpus_phones.tsv", tmp_path / "model.npz",
                                settings=settings, track_path=tmp_path / "track.npz")


def test_weights_of_another_corpus_length_are_refused_with_their_name_and_no_model(tmp_path):
    labels, weights = corpus()
    write_labels(tmp_path / "corpus_phones.tsv", labels)
    np.savez(tmp_path / "weights.npz", weights=weights[:-5])
    with pytest.raises(InputError, match=r"weights\.npz.*frames.*corpus animation again") as error:
        synthesis.train_weights(tmp_path / "weights.npz", tmp_path / "corpus_phones.tsv", tmp_path / "model.npz")
    assert error.value.stale == str(tmp_path / "weights.npz")  # the stage layer adds the rule to rerun
    assert not (tmp_path / "model.npz").exists()


def test_a_model_of_other_examples_or_an_empty_utterance_is_refused(trained):
    folder, _ = trained
    models = trained_models(folder)
    with pytest.raises(InputError, match=r"model\.npz: models 4 example weights, the examples are 5"):
        synthesize_weights(models, ["SIL"] * 5, 5, where=folder / "model.npz")
    with pytest.raises(InputError, match=r"zero length"):
        synthesize_weights(models, [], 4)


def test_the_eyes_and_brows_blink_as_the_corpus_frames_behind_the_face_video(rig):
    prepared = prepared_rig(rig)
    names = ["neutral", *rig.shape_names]
    upper = {name for name, flag in zip(names, upper_face_examples(prepared)) if flag}
    assert {"eyeBlink_L", "eyeBlink_R", "browInnerUp", "eyeWide_L"} <= upper
    assert not upper & {"neutral", "jawOpen", "mouthClose", "mouthPucker", "mouthSmile_L", "cheekPuff"}
    # the corpus: speech, then a silent stretch with a blink in it (the background the face video uses)
    corpus_labels = np.array(["AA"] * 20 + ["SIL"] * 30 + ["M"] * 10)
    corpus_weights = np.zeros((60, len(names)))
    blink = names.index("eyeBlink_L")
    corpus_weights[22:25, blink] = 1.0
    speech_weights = np.full((8, len(names)), 0.1)
    mixed = with_background_upper_face(speech_weights, upper_face_examples(prepared), corpus_weights, corpus_labels)
    picks = phones.background_frames(corpus_labels, 8)
    np.testing.assert_array_equal(mixed[:, blink], corpus_weights[picks, blink])
    assert mixed[:, blink].max() == 1.0  # the silence starts at frame 20: its blink at 22-24 is behind frames 2-4
    lower = ~upper_face_examples(prepared)
    np.testing.assert_array_equal(mixed[:, lower], speech_weights[:, lower])


def test_speech_weights_stay_within_what_the_corpus_animation_gave_each_example(trained):
    folder, _ = trained
    model = trained_models(folder)
    labels = ["SIL"] * 4 + ["AA"] * 3 + ["M"] * 2 + ["UW"] * 3 + ["SIL"] * 4  # short phones: the model overshoots
    rng = np.random.default_rng(3)
    vertices = rng.normal(size=(4, 6, 3))
    prepared = {"vertices": vertices, "handles": np.arange(6).repeat(8), "reference": 0}
    corpus_labels, corpus_weights = corpus()
    corpus_weights = np.clip(corpus_weights, 0.0, 0.8)  # as a bounded solve gives them, one example held lower
    free = synthesize_weights(model, labels, 4)
    bounded = speech_weights(prepared, model, labels, corpus_weights, corpus_labels)
    low, high = corpus_weights.min(axis=0), corpus_weights.max(axis=0)
    assert ((free < low) | (free > high)).any()  # without the hold some frame leaves the range
    assert (bounded >= low).all() and (bounded <= high).all()
    inside = (free >= low) & (free <= high)
    np.testing.assert_array_equal(bounded[inside], free[inside])  # and nothing else moves
