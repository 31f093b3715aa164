"""glTF export: morph targets and a weights animation, read back with pygltflib, checked by the Khronos validator."""
import numpy as np
import pygltflib
import pytest

from talkmesh.core.errors import InputError
from talkmesh.export.blendshapes import export_glb, load_blendshape_basis
from talkmesh.io.gltf import find_validator, read_glb, validate_glb, vertex_normals, write_glb

needs_validator = pytest.mark.skipif(
    find_validator() is None,
    reason="the Khronos glTF-Validator needs Node.js and `npm install gltf-validator` in tools/")


def small_rig(seed=0, columns=10, rows=8, shape_count=4):
    """A sheet with local bumps as targets: two move a corner only (stored sparse), two move everything."""
    rng = np.random.default_rng(seed)
    x, y = np.meshgrid(np.linspace(-5, 5, columns), np.linspace(-4, 4, rows), indexing="ij")
    neutral = np.column_stack([x.ravel(), y.ravel(), np.cos(0.3 * x.ravel())])
    ids = np.arange(columns * rows).reshape(columns, rows)
    a, b, c, d = ids[:-1, :-1].ravel(), ids[1:, :-1].ravel(), ids[1:, 1:].ravel(), ids[:-1, 1:].ravel()
    faces = np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
    targets = rng.normal(scale=0.4, size=(shape_count, len(neutral), 3))
    targets[:2, neutral[:, 0] < 2] = 0.0
    weights = rng.uniform(0, 1, size=(7, shape_count))
    return neutral, faces, targets, [f"shape{index}" for index in range(shape_count)], weights


def test_glb_reads_back_with_pygltflib(tmp_path):
    neutral, faces, targets, names, weights = small_rig()
    path = tmp_path / "face.glb"
    write_glb(path, neutral, faces, targets, names, weights, fps=25)

    document = pygltflib.GLTF2().load_binary(str(path))
    mesh = document.meshes[0]
    assert mesh.extras["targetNames"] == names
    assert len(mesh.primitives[0].targets) == len(names)
    sampler = document.animations[0].samplers[0]
    assert sampler.interpolation == "LINEAR"
    assert document.animations[0].channels[0].target.path == "weights"
    assert document.accessors[sampler.input].max == pytest.approx([6 / 25])
    sparse_targets = [document.accessors[target["POSITION"]].sparse is not None
                      for target in mesh.primitives[0].targets]
    assert sparse_targets == [True, True, False, False]

    back = read_glb(path)
    np.testing.assert_allclose(back["neutral"], neutral * 0.01, rtol=1e-6, atol=1e-9)   # metres
    np.testing.assert_allclose(back["targets"], targets * 0.01, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(back["weights"], weights, atol=1e-7)
    np.testing.assert_allclose(back["times_s"], np.arange(7) / 25, atol=1e-7)
    assert back["faces"].tolist() == faces.tolist()


def test_glb_step_interpolation_and_units(tmp_path):
    neutral, faces, targets, names, weights = small_rig()
    path = tmp_path / "face.glb"
    write_glb(path, neutral, faces, targets, names, weights, fps=30000 / 1001, interpolation="STEP",
              meters_per_unit=1.0, sparse=False)
    back = read_glb(path)
    assert back["interpolation"] == "STEP"
    np.testing.assert_allclose(back["targets"], targets, rtol=1e-6, atol=1e-7)


def test_vertex_normals_are_unit_and_face_the_viewer():
    neutral, faces, *_ = small_rig()
    normals = vertex_normals(neutral, faces)
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1, atol=1e-6)
    assert (normals[:, 2] > 0.5).all()


@needs_validator
def test_khronos_validator_reports_no_errors(tmp_path):
    neutral, faces, targets, names, weights = small_rig()
    path = tmp_path / "face.glb"
    write_glb(path, neutral, faces, targets, names, weights, fps=30000 / 1001)
    report = validate_glb(path)
    assert report["numErrors"] == 0, report["messages"]
    assert report["numWarnings"] == 0, report["messages"]


@needs_validator
def test_khronos_validator_is_live(tmp_path):
    """A truncated file must fail it, so a passing run means something."""
    neutral, faces, targets, names, weights = small_rig()
    path = tmp_path / "face.glb"
    write_glb(path, neutral, faces, targets, names, weights, fps=30)
    broken = tmp_path / "broken.glb"
    broken.write_bytes(path.read_bytes()[:-200])
    assert validate_glb(broken)["numErrors"] > 0


def test_bad_weights_and_shapes_are_refused(tmp_path):
    neutral, faces, targets, names, weights = small_rig()
    weights[3, 1] = np.nan
    with pytest.raises(InputError, match="NaN"):
        write_glb(tmp_path / "face.glb", neutral, faces, targets, names, weights, fps=30)
    with pytest.raises(ValueError, match="targets"):
        write_glb(tmp_path / "face.glb", neutral, faces, targets[:, :-1], names, weights, fps=30)
    assert not list(tmp_path.iterdir())


def test_export_glb_fits_a_folder_and_saves_the_weights(tmp_path):
    from talkmesh.io.ply import write_ply

    neutral, faces, targets, names, weights = small_rig()
    names = ["jawOpen", "mouthPucker", "eyeBlink_L", "eyeBlink_R"]
    examples = tmp_path / "examples.npz"
    np.savez(examples, names=np.array(["neutral", *names]), vertices=np.concatenate([[neutral], neutral + targets]),
             faces=faces, reference=0)
    for frame, frame_weights in enumerate(weights):
        write_ply(tmp_path / "meshes" / f"{frame:06d}.ply", neutral + np.tensordot(frame_weights, targets, 1), faces)
    figures = export_glb(tmp_path / "face.glb", tmp_path / "meshes", examples, 30,
                         weights_path=tmp_path / "weights.npz")
    assert figures["frame_count"] == 7 and figures["fit_error_max"] < 1e-5   # PLY's float32 only
    with np.load(tmp_path / "weights.npz") as saved:
        np.testing.assert_allclose(saved["weights"], weights, atol=1e-5)
        assert saved["names"].tolist() == names and saved["fit_error_max"].shape == (7,)
    assert read_glb(tmp_path / "face.glb")["target_names"] == names


@needs_validator
def test_worked_example_glb_is_valid_and_within_its_fit_error(tiny_run, tmp_path):
    folder = tiny_run / "drive" / "heldout01" / "meshes"
    path = tmp_path / "heldout01.glb"
    figures = export_glb(path, folder, tiny_run / "meshik" / "examples.npz", 30000 / 1001,
                         weights_path=tmp_path / "weights.npz")
    report = validate_glb(path)
    assert report["numErrors"] == 0, report["messages"]
    basis = load_blendshape_basis(tiny_run / "meshik" / "examples.npz")
    back = read_glb(path)
    assert back["target_names"] == list(basis.names)
    from talkmesh.io.usd import read_mesh_frame

    for frame in (0, 40, figures["frame_count"] - 1):
        vertices, _ = read_mesh_frame(folder / f"{frame:06d}.ply")
        played = (back["neutral"] + np.tensordot(back["weights"][frame], back["targets"], axes=1)) / 0.01
        assert np.linalg.norm(played - vertices, axis=1).max() <= figures["fit_error_max"] + 1e-3
