"""The Multidimensional Morphable Model on a small synthetic mouth: a textured blob deformed by known smooth warps."""
import cv2
import numpy as np
import pytest

from talkmesh.core.errors import InputError
from talkmesh.corpus import flow
from talkmesh.mmm import analysis, morphable, paste, warp

WIDTH, HEIGHT = 64, 40


def textured_mouth(seed=3):
    """(HEIGHT, WIDTH, 3) uint8: blurred colour noise with a dark lip line, like a closed mouth."""
    rng = np.random.default_rng(seed)
    noise = rng.normal(size=(HEIGHT // 2, WIDTH // 2, 3)).astype(np.float32)
    image = cv2.resize(noise, (WIDTH, HEIGHT), interpolation=cv2.INTER_CUBIC)
    image = cv2.GaussianBlur(image, (0, 0), 1.0) * 0.12 + np.float32([0.35, 0.45, 0.6])
    y, x = np.mgrid[0:HEIGHT, 0:WIDTH]
    lips = np.exp(-(((x - WIDTH / 2) / 18.0) ** 2) - ((y - HEIGHT / 2) / 5.0) ** 2)
    image = image * (1 - 0.5 * lips[..., None]) + np.float32([0.2, 0.2, 0.55]) * 0.5 * lips[..., None]
    return np.clip(image * 255, 0, 255).astype(np.uint8)


def deform(reference, opening, stretch):
    """The reference with its lower half pushed down by ``opening`` px and stretched sideways by ``stretch``."""
    y, x = np.mgrid[0:HEIGHT, 0:WIDTH].astype(np.float32)
    envelope = np.exp(-((x - WIDTH / 2) / 20.0) ** 2)
    below = 1 / (1 + np.exp(-(y - HEIGHT / 2) / 2.0))
    displacement_y = opening * envelope * below
    displacement_x = stretch * (x - WIDTH / 2) / (WIDTH / 2) * np.exp(-((y - HEIGHT / 2) / 12.0) ** 2)
    # frame(q) = reference(q - D(q)): content moves by D (small, smooth)
    return cv2.remap(reference, (x - displacement_x).astype(np.float32), (y - displacement_y).astype(np.float32),
                     cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_REFLECT)


def synthetic_corpus(frames=160, seed=0):
    """Frames following smooth random opening/stretch, and DIS flows from frame 0 (as the flow stage does)."""
    rng = np.random.default_rng(seed)
    reference = textured_mouth()
    knots = rng.uniform([0, -2], [5, 2], size=(frames // 8 + 2, 2))
    knots[0] = 0
    controls = np.stack([np.interp(np.arange(frames) / 8, np.arange(len(knots)), knots[:, k]) for k in range(2)], 1)
    images = np.stack([reference] + [deform(reference, o, s) for o, s in controls[1:]])
    flows = np.stack([flow.flow_to_reference(images[0], image, "dis_medium") for image in images])
    return images, flows, controls


@pytest.fixture(scope="module")
def corpus():
    return synthetic_corpus()


@pytest.fixture(scope="module")
def model(corpus):
    images, flows, _ = corpus
    train = np.ones(len(images), bool)
    train[120:] = False  # held out for the round trip
    return morphable.build_model(images, flows, n_prototypes=10, train_frames=train, neighbours=6)


def test_prototypes_are_real_training_frames_and_the_reference_is_frame_zero(corpus, model):
    images, _, _ = corpus
    assert model.prototype_count == 10
    assert model.prototype_frames[0] == 0 and len(set(model.prototype_frames.tolist())) == 10
    assert np.all(model.prototype_frames < 120), "a held-out frame became a prototype"
    for index, image in zip(model.prototype_frames, model.prototype_images):
        np.testing.assert_array_equal(morphable.to_uint8_image(image), images[index])
    assert np.all(model.prototype_flows[0] == 0)
    assert set(model.flow_kinds[1:]) <= {"direct", "concatenated"}
    # the parameters map to prototype weights summing to one
    parameters = model.prototype_parameters()
    alpha, beta = model.split(parameters[4])
    np.testing.assert_allclose(model.shape_weights(alpha).sum(), 1, atol=1e-9)
    np.testing.assert_allclose(model.texture_weights(beta), np.eye(10)[4], atol=1e-6)


def test_synthesizing_a_prototypes_parameters_reproduces_it(model):
    parameters = model.prototype_parameters()
    for index in range(model.prototype_count):
        alpha, beta = model.split(parameters[index])
        image = warp.synthesize(model, alpha, beta)
        assert morphable.psnr_db(image, model.prototype_images[index], model.mask) > 45


def test_forward_splatting_and_backward_synthesis_agree(model):
    parameters = model.prototype_parameters()
    mixed = parameters[1] * 0.5 + parameters[3] * 0.3 + parameters[0] * 0.2
    alpha, beta = model.split(mixed)
    backward = warp.synthesize(model, alpha, beta)
    forward = warp.synthesize(model, alpha, beta, method="forward")
    assert np.abs(backward - forward)[model.mask].mean() < 0.01


def test_analysis_then_synthesis_reproduces_held_out_frames(corpus, model):
    images, flows, _ = corpus
    result = analysis.analyze_frames(model, images, flows, start=120, stop=160, iterations=2)
    assert result.parameters.shape == (40, model.dimensions)
    assert result.psnr_db.mean() > 33 and result.psnr_db.min() > 28
    alpha, beta = analysis.analyze(model, images[140], flows[140])
    image = warp.synthesize(model, alpha, beta)
    assert morphable.psnr_db(image, morphable.to_float_image(images[140]), model.mask) > 30
    # chunks give the same parameters as one range
    chunk = analysis.analyze_frames(model, images, flows, start=130, stop=135, iterations=2)
    np.testing.assert_allclose(chunk.parameters, result.parameters[10:15], atol=1e-6)


def test_analysis_refinement_improves_on_the_flow_start(corpus, model):
    images, flows, _ = corpus
    start = analysis.analyze_frames(model, images, flows, start=125, stop=135, iterations=0).psnr_db
    refined = analysis.analyze_frames(model, images, flows, start=125, stop=135, iterations=4).psnr_db
    assert np.all(refined >= start - 1e-6) and refined.mean() > start.mean()


def test_model_save_and_load_round_trip(tmp_path, model):
    path = tmp_path / "model.npz"
    model.save(path)
    loaded = morphable.load_model(path)
    np.testing.assert_array_equal(loaded.prototype_frames, model.prototype_frames)
    np.testing.assert_array_equal(loaded.shape_basis, model.shape_basis)
    assert list(loaded.flow_kinds) == list(model.flow_kinds) and loaded.info["n_prototypes"] == 10
    alpha, beta = model.split(model.prototype_parameters()[2])
    np.testing.assert_array_equal(warp.synthesize(loaded, alpha, beta), warp.synthesize(model, alpha, beta))


def test_load_model_rejects_a_file_that_is_not_a_model(tmp_path):
    path = tmp_path / "other.npz"
    np.savez(path, something=np.zeros(3))
    with pytest.raises(InputError, match="not an MMM model"):
        morphable.load_model(path)


def test_corpus_too_short_for_the_prototypes_is_an_input_error(corpus):
    images, flows, _ = corpus
    with pytest.raises(InputError, match=r"30 training frames, too few for 46 prototypes.*lower mmm.prototypes"):
        morphable.build_model(images[:30], flows[:30], n_prototypes=46)


def test_frames_and_flows_of_different_lengths_are_an_input_error(corpus):
    images, flows, _ = corpus
    with pytest.raises(InputError, match="flows for 50"):
        morphable.build_model(images[:60], flows[:50], n_prototypes=4)


def test_concatenated_flow_composes_steps(corpus):
    images, _, _ = corpus
    chain = morphable.concatenate_flows([images[0], images[4], images[8]])
    direct = flow.flow_to_reference(images[0], images[8])
    mask = morphable.mouth_mask((WIDTH, HEIGHT))
    assert np.abs(chain - direct)[mask].mean() < 0.3


def test_paste_mouth_puts_the_crop_in_its_box():
    frame = np.zeros((30, 40, 3), np.uint8)
    crop = np.ones((10, 20, 3), np.float32)
    out = paste.paste_mouth(frame, crop, (5, 8, 25, 18))
    assert out[8:18, 5:25].min() == 255 and out.sum() == 255 * 10 * 20 * 3


def opening_flow(gap, width=WIDTH, height=HEIGHT, line=HEIGHT / 2, softness=0.6):
    """(h, w, 2) flow parting a closed lip line ``gap`` px: rows above the line go up, rows below go down, the
    change packed into about a pixel at the line (an expansion of ``gap`` there, as where real lips part)."""
    y, x = np.mgrid[0:height, 0:width].astype(np.float32)
    envelope = np.exp(-((x - width / 2) / (width / 3)) ** 2)
    part = np.tanh((y - line) / softness)  # -1 above, +1 below, steep at the line
    flow_field = np.zeros((height, width, 2), np.float32)
    flow_field[..., 1] = 0.5 * gap * envelope * part
    return flow_field


@pytest.mark.parametrize("gap", [2.0, 8.0, 14.0])
def test_flow_inversion_finds_the_lip_line_a_parted_mouth_comes_from(gap):
    # inside the opening, s = p + C(p) comes from a thin band at the lip line: a Newton start at s - C(s)
    # lands on one lip and stays there (residuals of several pixels, and the lips' colour fills the mouth)
    flow_field = opening_flow(gap)
    inverse = warp._invert_flow(flow_field, 10)
    y, x = np.mgrid[0:HEIGHT, 0:WIDTH].astype(np.float32)
    px, py = x + inverse[..., 0], y + inverse[..., 1]
    back_x = px + cv2.remap(flow_field[..., 0], px, py, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    back_y = py + cv2.remap(flow_field[..., 1], px, py, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    residual = np.hypot(back_x - x, back_y - y)
    inner = (slice(3, HEIGHT - 3), slice(3, WIDTH - 3))  # the map leaves the image at its top and bottom edges
    assert np.percentile(residual[inner], 99) < 0.05, np.percentile(residual[inner], [50, 99, 100])
    assert residual[inner].max() < 0.5
