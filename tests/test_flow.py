"""Dense flow to the reference: convention, accuracy on a known smooth warp, warping back, chunking."""
import cv2
import numpy as np
import pytest

from talkmesh.corpus import flow
from talkmesh.studio.textures import noise_texture


def textured_image(seed, size=(160, 120)):
    """Multi-octave blurred noise, (h, w) uint8: texture at every scale, like skin under studio light."""
    return noise_texture(seed, size, decay=0.6)



def smooth_flow(size=(160, 120)):
    """A known smooth flow, (h, w, 2) float32: translation, rotation, scale and a sinusoid, up to ~4 px."""
    width, height = size
    y, x = np.mgrid[0:height, 0:width].astype(np.float32)
    cx, cy = width / 2, height / 2
    angle, scale = np.deg2rad(1.5), 0.015
    u = 1.5 + scale * (x - cx) - angle * (y - cy) + 0.8 * np.sin(2 * np.pi * y / height)
    v = -1.0 + angle * (x - cx) + scale * (y - cy) + 0.6 * np.cos(2 * np.pi * x / width)
    return np.stack([u, v], axis=-1).astype(np.float32)


@pytest.fixture(scope="module")
def known_pair():
    """frame, and reference = frame sampled along the true flow, so reference(p) = frame(p + true(p))."""
    frame = textured_image(0)
    true = smooth_flow()
    grid_y, grid_x = np.mgrid[0:true.shape[0], 0:true.shape[1]].astype(np.float32)
    reference = cv2.remap(frame, grid_x + true[..., 0], grid_y + true[..., 1], cv2.INTER_CUBIC,
                          borderMode=cv2.BORDER_REFLECT)
    inner = np.zeros(true.shape[:2], bool)
    inner[12:-12, 12:-12] = True
    return reference, frame, true, inner


@pytest.mark.parametrize("method, max_error_px", [("dis_medium", 0.15), ("dis_fast", 0.4), ("dis_ultrafast", 0.5),
                                                  ("farneback", 0.15), ("deepflow", 0.15)])
def test_flow_to_reference_recovers_known_flow(known_pair, method, max_error_px):
    reference, frame, true, inner = known_pair
    estimated = flow.flow_to_reference(reference, frame, method=method)
    assert estimated.shape == true.shape and estimated.dtype == np.float32
    endpoint_error = np.linalg.norm(estimated - true, axis=-1)[inner].mean()
    assert endpoint_error < max_error_px


def test_warp_back_of_known_flow_matches_reference(known_pair):
    reference, frame, true, inner = known_pair
    unwarped = flow.warp_back_residual(reference, frame, np.zeros_like(true), inner)
    # Even the true flow leaves about 2 grey levels: bilinear resampling of a fine 8-bit texture.
    with_true_flow = flow.warp_back_residual(reference, frame, true, inner)
    estimated = flow.flow_to_reference(reference, frame)
    warped = flow.warp_back_residual(reference, frame, estimated, inner)
    assert with_true_flow < 2.5
    assert warped < with_true_flow + 0.5
    assert unwarped > 8 * warped


def test_warp_back_follows_the_flow_convention():
    frame = np.zeros((20, 30), np.float32)
    frame[10, 17] = 1.0
    shift = np.zeros((20, 30, 2), np.float32)
    shift[..., 0] = 2.0  # reference(p) = frame(p + (2, 0))
    warped = flow.warp_back(frame, shift)
    assert warped[10, 15] == 1.0 and warped.sum() == 1.0


def test_colour_and_float_inputs_give_the_same_flow(known_pair):
    reference, frame, _, _ = known_pair
    grey = flow.flow_to_reference(reference, frame)
    colour = flow.flow_to_reference(cv2.cvtColor(reference, cv2.COLOR_GRAY2BGR), cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR))
    floats = flow.flow_to_reference(reference / 255.0, frame / 255.0)
    assert np.array_equal(grey, colour) and np.array_equal(grey, floats)


def test_flows_to_reference_streams_a_generator(known_pair):
    reference, frame, _, _ = known_pair
    flows = list(flow.flows_to_reference(reference, (frame for _ in range(3))))
    assert len(flows) == 3 and np.array_equal(flows[0], flows[2])


def test_unknown_method_is_rejected(known_pair):
    reference, frame, _, _ = known_pair
    with pytest.raises(ValueError, match="dis_medium"):
        flow.flow_to_reference(reference, frame, method="magic")


def test_frame_chunks_cover_every_frame_once():
    assert flow.frame_chunks(10, 4) == [(0, 4), (4, 8), (8, 10)]
    assert flow.frame_chunks(8, 4) == [(0, 4), (4, 8)]
    assert flow.frame_chunks(0, 4) == []
    chunks = flow.frame_chunks(1001, 97)
    assert [frame for start, stop in chunks for frame in range(start, stop)] == list(range(1001))
    with pytest.raises(ValueError):
        flow.frame_chunks(10, 0)
