"""USD export: time-sampled points at the video rate, stage metadata, audio prim, USD's own validation."""
from fractions import Fraction

import numpy as np
import pytest
from pxr import Usd, UsdGeom, UsdMedia

from talkmesh.core.errors import InputError
from talkmesh.io.audio import write_wav
from talkmesh.io.ply import read_ply, write_ply
from talkmesh.io.usd import iterate_mesh_frames, read_mesh_frame, read_usd_points, validate_usd, write_usd

FPS = Fraction(30000, 1001)


def grid_mesh(columns=12, rows=9):
    """A wavy sheet in centimetres, y up, z toward the viewer."""
    x, y = np.meshgrid(np.linspace(-6, 6, columns), np.linspace(-4, 4, rows), indexing="ij")
    vertices = np.column_stack([x.ravel(), y.ravel(), 0.5 * np.sin(x.ravel()) * np.cos(y.ravel())])
    ids = np.arange(columns * rows).reshape(columns, rows)
    a, b, c, d = ids[:-1, :-1].ravel(), ids[1:, :-1].ravel(), ids[1:, 1:].ravel(), ids[:-1, 1:].ravel()
    return vertices, np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])


@pytest.fixture
def animation(tmp_path):
    """Six PLY frames of a sheet opening like a jaw, and one second of a tone as the audio."""
    neutral, faces = grid_mesh()
    folder = tmp_path / "meshes"
    frames = []
    for frame in range(6):
        vertices = neutral.copy()
        vertices[:, 1] -= 0.3 * frame * np.clip(-neutral[:, 1], 0, None) / 4 + 1e-3 * frame * neutral[:, 0]
        write_ply(folder / f"{frame:06d}.ply", vertices, faces)
        frames.append(vertices)
    audio = tmp_path / "audio.wav"
    write_wav(audio, 0.1 * np.sin(np.linspace(0, 2 * np.pi * 220, 16000)).astype(np.float32), 16000)
    return folder, faces, np.array(frames), audio


@pytest.mark.parametrize("suffix", [".usda", ".usdc"])
def test_usd_points_equal_the_ply_vertices_at_their_time_codes(tmp_path, animation, suffix):
    folder, faces, frames, audio = animation
    path = tmp_path / "out" / f"face{suffix}"
    assert write_usd(path, folder, faces, FPS, audio_path=audio) == 6

    points, fps = read_usd_points(path, [0, 3, 5])
    for index, frame in enumerate([0, 3, 5]):
        vertices, _ = read_ply(folder / f"{frame:06d}.ply")
        np.testing.assert_array_equal(points[index], vertices.astype(np.float32))
    assert fps == pytest.approx(30000 / 1001, rel=1e-12)


def test_usd_stage_has_frame_range_units_extent_and_audio(tmp_path, animation):
    folder, faces, frames, audio = animation
    path = tmp_path / "face.usda"
    write_usd(path, folder, faces, FPS, audio_path=audio)
    stage = Usd.Stage.Open(str(path))
    assert stage.GetDefaultPrim().GetPath() == "/Face"
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.y
    assert UsdGeom.GetStageMetersPerUnit(stage) == pytest.approx(0.01)
    assert stage.GetTimeCodesPerSecond() == stage.GetFramesPerSecond() == pytest.approx(29.97003, abs=1e-5)
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (0, 5)

    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/Face/Mesh"))
    assert mesh.GetPointsAttr().GetTimeSamples() == [0, 1, 2, 3, 4, 5]
    assert np.asarray(mesh.GetFaceVertexIndicesAttr().Get()).reshape(-1, 3).tolist() == faces.tolist()
    extent = np.asarray(mesh.GetExtentAttr().Get(Usd.TimeCode(4)))
    np.testing.assert_allclose(extent, [frames[4].min(axis=0), frames[4].max(axis=0)], atol=1e-5)

    sound = UsdMedia.SpatialAudio(stage.GetPrimAtPath("/Face/Audio"))
    assert sound.GetAuralModeAttr().Get() == UsdMedia.Tokens.nonSpatial
    assert sound.GetStartTimeAttr().Get() == 0
    resolved = (path.parent / sound.GetFilePathAttr().Get().path).resolve()
    assert resolved == audio.resolve()


def test_usd_passes_usd_validation_with_no_errors(tmp_path, animation):
    folder, faces, _, audio = animation
    for suffix in (".usda", ".usdc"):
        path = tmp_path / f"face{suffix}"
        write_usd(path, folder, faces, FPS, audio_path=audio)
        issues = validate_usd(path)
        assert [issue for issue in issues if issue[0] == "Error"] == [], issues


def test_usd_validation_catches_what_a_real_file_must_have(tmp_path):
    """The validator is live: a bare stage without upAxis, metersPerUnit and defaultPrim fails it."""
    path = tmp_path / "bare.usda"
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.Mesh.Define(stage, "/Mesh")
    stage.Save()
    assert any(issue[0] == "Error" for issue in validate_usd(path))


def test_usd_z_up_rotates_the_face_to_look_down_minus_y(tmp_path, animation):
    folder, faces, frames, _ = animation
    path = tmp_path / "face.usdc"
    write_usd(path, folder, faces, 24, up_axis="Z")
    points, fps = read_usd_points(path, [2])
    np.testing.assert_allclose(points[0], np.column_stack([frames[2][:, 0], -frames[2][:, 2], frames[2][:, 1]]),
                               atol=1e-6)
    assert fps == 24
    assert UsdGeom.GetStageUpAxis(Usd.Stage.Open(str(path))) == UsdGeom.Tokens.z


def test_usd_takes_arrays_as_frames(tmp_path, animation):
    _, faces, frames, _ = animation
    path = tmp_path / "face.usdc"
    assert write_usd(path, frames, faces, 30) == 6
    np.testing.assert_array_equal(read_usd_points(path, [1])[0][0], frames[1].astype(np.float32))


def test_mismatched_vertex_count_names_the_frame_and_leaves_no_file(tmp_path, animation):
    folder, faces, frames, _ = animation
    write_ply(folder / "000003.ply", frames[3][:-1], faces[:-12])
    path = tmp_path / "face.usda"
    with pytest.raises(InputError, match="000003.ply.*vertices"):
        write_usd(path, folder, faces, FPS)
    assert not path.exists() and not list(tmp_path.glob(".face*"))


def test_changed_triangles_name_the_frame(tmp_path, animation):
    folder, faces, frames, _ = animation
    write_ply(folder / "000002.ply", frames[2], faces[:, [0, 2, 1]])
    with pytest.raises(InputError, match="000002.ply.*triangles"):
        write_usd(tmp_path / "face.usda", folder, faces, FPS)


def test_nan_vertex_names_the_frame(tmp_path, animation):
    _, faces, frames, _ = animation
    frames[4, 7] = np.nan
    with pytest.raises(InputError, match="frame 4: vertex 7 is not finite"):
        write_usd(tmp_path / "face.usda", frames, faces, FPS)


def test_empty_folder_and_missing_audio_are_input_errors(tmp_path, animation):
    folder, faces, _, _ = animation
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(InputError, match="empty: holds no numbered PLY"):
        write_usd(tmp_path / "face.usda", empty, faces, FPS)
    with pytest.raises(InputError, match="nothere.wav: does not exist"):
        write_usd(tmp_path / "face.usda", folder, faces, FPS, audio_path=tmp_path / "nothere.wav")
    with pytest.raises(InputError, match="holds no frame"):
        list(iterate_mesh_frames([], faces))


def test_fast_frame_reader_matches_read_ply(animation, tmp_path):
    folder, faces, frames, _ = animation
    vertices, read_faces = read_mesh_frame(folder / "000005.ply")
    reference_vertices, reference_faces = read_ply(folder / "000005.ply")
    np.testing.assert_array_equal(vertices, reference_vertices)
    np.testing.assert_array_equal(read_faces, reference_faces)
    ascii_ply = tmp_path / "ascii.ply"  # anything but binary triangles goes through read_ply
    ascii_ply.write_text("ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
                         "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
                         "0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n")
    assert read_mesh_frame(ascii_ply)[1].tolist() == [[0, 1, 2], [0, 2, 3]]


def test_worked_example_exports_a_valid_stage(tiny_run, tmp_path):
    folder = tiny_run / "drive" / "heldout01" / "meshes"
    _, faces = read_ply(folder / "000000.ply")
    path = tmp_path / "heldout01.usdc"
    count = write_usd(path, folder, faces, FPS, audio_path=tiny_run / "demo" / "heldout" / "heldout01" / "audio.wav")
    assert count == len(list(folder.glob("*.ply")))
    assert [issue for issue in validate_usd(path) if issue[0] == "Error"] == []
