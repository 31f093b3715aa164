"""EXR flow files: exact round trips, chunk files, and clear errors for damaged files."""
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from talkmesh.core.errors import InputError
from talkmesh.io import exr

RERUN = "rebuild the flows"


def random_flow(seed, shape=(24, 32)):
    return np.random.default_rng(seed).normal(0.0, 5.0, (*shape, 2)).astype(np.float32)


@pytest.mark.parametrize("compression", ["zstd", "zip"])
def test_flow_round_trip_is_exact(tmp_path, compression):
    flow = random_flow(0)
    flow[0, 0] = [np.inf, -0.0]
    path = tmp_path / "flow.exr"
    exr.write_flow(path, flow, {"frame": 7, "method": "dis_medium", "scale": 0.5}, compression=compression)
    assert np.array_equal(exr.read_flow(path), flow)
    attributes = exr.read_attributes(path)
    assert attributes["frame"] == 7 and attributes["method"] == "dis_medium"
    assert attributes["scale"] == pytest.approx(0.5)


def test_strided_and_float64_flows_are_stored_by_value(tmp_path):
    flow = random_flow(1, (32, 24)).astype(np.float64).transpose(1, 0, 2)  # a non-contiguous view
    exr.write_flow(tmp_path / "flow.exr", flow)
    assert np.array_equal(exr.read_flow(tmp_path / "flow.exr"), flow.astype(np.float32))


def test_chunk_round_trip_keeps_frames_and_order(tmp_path):
    flows = np.stack([random_flow(seed) for seed in range(4)])
    path = tmp_path / "chunk.exr"
    exr.write_flow_chunk(path, flows, start_frame=100, attributes={"method": "dis_medium"})
    frames, read = exr.read_flow_chunk(path)
    assert frames.tolist() == [100, 101, 102, 103]
    assert np.array_equal(read, flows)
    assert exr.read_attributes(path)["chunk_frames"] == 4


def test_chunk_file_is_not_a_single_flow(tmp_path):
    exr.write_flow_chunk(tmp_path / "chunk.exr", [random_flow(0), random_flow(1)], start_frame=0)
    with pytest.raises(InputError, match="read_flow_chunk"):
        exr.read_flow(tmp_path / "chunk.exr", producer=RERUN)


def test_bad_flow_shape_raises_and_leaves_no_file(tmp_path):
    with pytest.raises(ValueError):
        exr.write_flow(tmp_path / "flow.exr", np.zeros((4, 5, 3), np.float32))
    assert list(tmp_path.iterdir()) == []


def assert_names_file_and_rerun(error, path):
    message = str(error.value)
    assert str(path) in message
    assert RERUN in message
    assert error.value.stale == str(path)


def test_corrupt_pixels_are_caught_by_the_checksum(tmp_path):
    path = tmp_path / "flow.exr"
    exr.write_flow(path, random_flow(0, (64, 64)), compression="zip")
    data = bytearray(path.read_bytes())
    middle = len(data) // 2
    data[middle:middle + 64] = bytes(64)
    path.write_bytes(bytes(data))
    with pytest.raises(InputError) as error:
        exr.read_flow(path, producer=RERUN)
    assert_names_file_and_rerun(error, path)


@pytest.mark.parametrize("keep", [0.1, 0.5, 0.99])
def test_truncated_file_raises_input_error(tmp_path, keep):
    path = tmp_path / "flow.exr"
    exr.write_flow(path, random_flow(0, (64, 64)))
    data = path.read_bytes()
    path.write_bytes(data[:int(len(data) * keep)])
    with pytest.raises(InputError) as error:
        exr.read_flow(path, producer=RERUN)
    assert_names_file_and_rerun(error, path)


def test_truncated_chunk_file_raises_input_error(tmp_path):
    path = tmp_path / "chunk.exr"
    exr.write_flow_chunk(path, [random_flow(seed, (64, 64)) for seed in range(3)], start_frame=0)
    data = path.read_bytes()
    path.write_bytes(data[:len(data) - 100])
    with pytest.raises(InputError) as error:
        exr.read_flow_chunk(path, producer=RERUN)
    assert_names_file_and_rerun(error, path)


def test_non_exr_and_missing_files_raise_input_error(tmp_path):
    text = tmp_path / "flow.exr"
    text.write_text("not an image")
    for path in (text, tmp_path / "missing.exr"):
        with pytest.raises(InputError) as error:
            exr.read_flow(path, producer=RERUN)
        assert_names_file_and_rerun(error, path)


def test_error_without_producer_still_says_what_to_do(tmp_path):
    path = tmp_path / "flow.exr"
    path.write_bytes(b"\x76\x2f\x31\x01" + bytes(40))
    with pytest.raises(InputError, match="delete the file and rebuild it"):
        exr.read_flow(path)


@pytest.fixture(scope="module")
def valid_file_bytes(tmp_path_factory):
    path = tmp_path_factory.mktemp("exr") / "flow.exr"
    exr.write_flow(path, random_flow(3, (16, 16)))
    return path.read_bytes()


def read_bytes_as_flow(tmp_path, data):
    path = tmp_path / "fuzz.exr"
    path.write_bytes(data)
    try:
        flow = exr.read_flow(path, producer=RERUN)
    except InputError as error:
        assert str(path) in str(error)
    else:
        assert flow.dtype == np.float32 and flow.ndim == 3 and flow.shape[2] == 2


@settings(max_examples=60, deadline=2000, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.binary(max_size=2048))
def test_read_flow_of_random_bytes_raises_input_error(tmp_path, data):
    read_bytes_as_flow(tmp_path, data)


@settings(max_examples=150, deadline=2000, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(cut=st.integers(0, 4000), edits=st.lists(st.tuples(st.integers(0, 4000), st.integers(0, 255)),
                                                 max_size=8))
def test_read_flow_of_damaged_exr_raises_input_error_or_reads(tmp_path, valid_file_bytes, cut, edits):
    data = bytearray(valid_file_bytes[:cut])
    for position, value in edits:
        if position < len(data):
            data[position] = value
    read_bytes_as_flow(tmp_path, bytes(data))
