"""The deliverables of CI's smoke run (the tiny_run fixture): preview, ARKit CSVs, report, and the exports opened in
Blender; and the ICT Face Model as the example meshes, from speech to .glb."""
import csv
import json
import os
import shutil
import subprocess

import numpy as np
import pytest
from conftest import HELD_OUT

from talkmesh.io.ply import read_ply
from talkmesh.io.video import VideoReader, probe, run_ffmpeg

CLIPS = [(kind, name) for kind in ("speech", "drive") for name in HELD_OUT]


def test_preview_shows_video_and_two_mesh_views_as_h264_with_the_audio(tiny_run):
    for kind, name in CLIPS:
        folder = tiny_run / f"{kind}/{name}"
        source = folder / "face.mp4" if kind == "speech" else tiny_run / f"demo/heldout/{name}/video.mp4"
        info = probe(folder / "preview.mp4")
        video = VideoReader(source)
        assert info["video"]["codec"] == "h264" and info["audio"]["codec"] == "aac"
        assert info["video"]["frames"] == len(list((folder / "meshes").glob("*.ply"))) == video.frame_count
        assert info["video"]["fps"] == video.frame_rate
        height = 240  # the preset's panels: the video scaled to 240 rows, two square mesh views
        assert (info["video"]["width"], info["video"]["height"]) == (round(video.size[0] * height / video.size[1]) + 2 * height, height)
        assert info["video"]["width"] % 2 == 0 and abs(info["video"]["duration_s"] - info["audio"]["duration_s"]) < 1 / 29.97
    assert "yuv420p" in run_ffmpeg(["-i", str(tiny_run / "speech/heldout01/preview.mp4")]).stderr


def test_preview_panels_hold_the_tracked_points_and_a_lit_mesh(tiny_run):
    from talkmesh.io.video import read_frames
    from talkmesh.report.preview import BACKGROUND_BGR

    frame = read_frames(tiny_run / "drive/heldout01/preview.mp4", [10])[0].astype(int)
    height = frame.shape[0]
    video_panel, front, three_quarter = frame[:, :-2 * height], frame[:, -2 * height:-height], frame[:, -height:]
    green = (video_panel[..., 1] > 200) & (video_panel[..., 0] < 140) & (video_panel[..., 2] < 140)
    assert green.sum() > 48  # the tracked points' dots
    background = np.round(np.array(BACKGROUND_BGR) * 255)
    for view in (front, three_quarter):
        mesh = np.abs(view - background).max(axis=2) > 20
        assert 0.05 < mesh.mean() < 0.7  # the face fills part of the panel
        assert view[mesh].mean() > 100  # lit, not black


def test_arkit_csvs_have_a_column_per_rig_shape_and_the_live_link_layout(tiny_run):
    with np.load(tiny_run / "meshik/examples.npz") as examples:
        names = [str(name) for name in examples["names"] if str(name) != "neutral"]
    folder = tiny_run / "speech/heldout01"
    frames = len(list((folder / "meshes").glob("*.ply")))
    rig = list(csv.reader((folder / "arkit.csv").open()))
    live_link = list(csv.reader((folder / "livelinkface.csv").open()))
    assert len(rig) == len(live_link) == frames + 1
    assert len(rig[0]) == 2 + len(names) == 2 + 43 and rig[1][1] == str(len(names))  # the demo rig's 43 ARKit shapes
    assert len(live_link[0]) == 2 + 52 + 9 and live_link[1][1] == "61"
    rig_table = {column: [float(row[index]) for row in rig[1:]] for index, column in enumerate(rig[0]) if index > 1}
    live_table = {column: [float(row[index]) for row in live_link[1:]] for index, column in enumerate(live_link[0])
                  if index > 1}
    for column, values in rig_table.items():
        assert values == live_table[column]  # the demo rig splits no shape, so both files agree
    with np.load(folder / "blendshape_weights.npz") as fitted:
        jaw = fitted["weights"][:, [str(name) for name in fitted["names"]].index("jawOpen")]
    np.testing.assert_allclose(rig_table["JawOpen"], np.clip(jaw, 0, 1), atol=1e-8)
    assert max(rig_table["JawOpen"]) > 0.05  # speech opens the jaw


@pytest.fixture(scope="module")
def report(repo_root, tiny_run, tmp_path_factory):
    """The tiny run's Snakemake report (a self-contained report.html), made once for the tests below."""
    report = tmp_path_factory.mktemp("report") / "report.html"
    result = subprocess.run(["snakemake", "-s", str(repo_root / "Snakefile"), "--directory", str(tiny_run.parent),
                             "--configfile", str(repo_root / "tests/config/tiny.yaml"), "--report", str(report)],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    return report


def test_report_collects_every_figure_and_table(tiny_run, report):
    page = report.read_text()
    figures = ["mmm/prototypes.png", "mmm/pca_spectra.png", "metrics.html", "benchmarks.png"]
    figures += [f"speech/{name}/{figure}" for name in HELD_OUT
                for figure in ("alignment.png", "trajectory.png")]
    figures += [f"{kind}/{name}/{figure}" for kind, name in CLIPS for figure in ("tracking.png", "mesh_stills.png")]
    for figure in figures:
        path = tiny_run / "report" / figure
        assert path.stat().st_size > 5000, figure
        assert f"results/report/{figure}" in page, figure
    table = (tiny_run / "report/metrics.html").read_text()
    assert "lip_vertex_error_percent" in table and "fit_error_max" in table and "point_error_mean_px" in table


def test_report_opens_in_chromium_without_missing_images(repo_root, report, tmp_path):
    if not (shutil.which("node") and shutil.which("chromium") and (repo_root / "tools/node_modules/puppeteer-core").is_dir()):
        pytest.skip("needs node, Debian's chromium and tools/node_modules (npm install in tools/)")
    result = subprocess.run(["node", str(repo_root / "tools/report_check.js"), str(report), str(tmp_path / "shot")],
                            capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    # 2 figures per utterance, 2 of the MMM, 2 per clip, the measures and the speed figure
    viewed = 2 * len(HELD_OUT) + 2 + 2 * len(CLIPS) + 2
    assert f"viewed {viewed} results, 0 images failed to load, page errors: []" in result.stdout


# --- Blender ------------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def blender_python():
    from talkmesh.export.blender import INSTALL_HINT, find_blender_python

    python = find_blender_python()
    if python is None:
        if os.environ.get("CI"):
            pytest.fail(f"CI has no Blender Python: {INSTALL_HINT}")
        pytest.skip(f"no Blender Python ({INSTALL_HINT})")
    return python


PICKS = [0, 41, -1]  # three frames: first, one inside, last


def test_blender_imports_the_usd_with_its_frames_and_exact_points(tiny_run, blender_python):
    from talkmesh.export.blender import blender_to_rig, inspect_in_blender

    folder = tiny_run / "speech/heldout01"
    plys = sorted((folder / "meshes").glob("*.ply"))
    frames = [range(len(plys))[pick] for pick in PICKS]
    scene = inspect_in_blender(folder / "animation.usdc", frames, python=blender_python)
    assert (scene["frame_start"], scene["frame_end"]) == (0, len(plys) - 1)  # Blender sets the stage's range
    assert scene["modifiers"] == ["MESH_SEQUENCE_CACHE"]
    for row, frame in enumerate(frames):
        truth = read_ply(plys[frame])[0]
        assert np.array_equal(scene["local"][row], truth.astype(np.float32))  # the points, bit for bit
        # Blender turns the y-up centimetre stage into its z-up metres by the object's transform
        np.testing.assert_allclose(blender_to_rig(scene["world"][row]), truth, atol=1e-4)
    # Blender 4.5's USD import keeps the scene's own rate (it maps time code k to frame k); the stage's rate:
    from talkmesh.io.usd import read_usd_points

    assert abs(read_usd_points(folder / "animation.usdc", [0])[1] - 30000 / 1001) < 1e-9


def test_blender_imports_the_glb_within_its_fit_error(tiny_run, blender_python):
    from talkmesh.export.blender import blender_to_rig, inspect_in_blender

    folder = tiny_run / "speech/heldout01"
    plys = sorted((folder / "meshes").glob("*.ply"))
    with np.load(folder / "blendshape_weights.npz") as fitted:
        fit_error_cm, names = fitted["fit_error_max"], [str(name) for name in fitted["names"]]
    scene = inspect_in_blender(folder / "animation.glb", PICKS, scene_fps=30000 / 1001, at_keys=True,
                               python=blender_python)
    assert scene["shape_keys"] == ["Basis", *names]
    keys = np.array(scene["key_frames"])
    assert len(keys) == len(plys)
    # The add-on turns seconds into frames with fps * fps_base; its inverse gives the file's key times back.
    times_s = keys / (scene["scene_fps"] * scene["scene_fps_base"])
    np.testing.assert_allclose(np.diff(times_s), 1001 / 30000, rtol=1e-5)
    assert times_s[0] == 0
    for row, pick in enumerate(PICKS):
        frame = range(len(plys))[pick]
        distance = np.linalg.norm(blender_to_rig(scene["world"][row]) - read_ply(plys[frame])[0], axis=1)
        assert distance.max() <= fit_error_cm[frame] + 1e-4  # plus float32 metres in the file
        assert distance.max() >= fit_error_cm[frame] - 1e-4  # the same fit, not a better or worse one


def test_blend_and_fbx_rules_make_files_blender_opens(repo_root, tiny_run, blender_python, tmp_path):
    from talkmesh.export.blender import blender_to_rig, inspect_in_blender

    run = tmp_path / "run"
    shutil.copytree(tiny_run.parent, run, symlinks=True)  # the shared run stays as it is; times are kept
    folder = run / "results/speech/heldout01"
    settings = tmp_path / "blender.yaml"
    settings.write_text(f"export: {{blend: true, fbx: true, blender_python: '{blender_python}'}}\n")
    result = subprocess.run(["snakemake", "results/speech/heldout01/animation.blend",
                             "results/speech/heldout01/animation.fbx",
                             "-s", str(repo_root / "Snakefile"), "--directory", str(run), "--cores", "2",
                             "--configfile", str(repo_root / "tests/config/tiny.yaml"), str(settings)],
                            capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr[-3000:]
    assert "rule export_glb" not in result.stdout + result.stderr  # Blender starts from the run's .glb
    plys = sorted((folder / "meshes").glob("*.ply"))
    with np.load(folder / "blendshape_weights.npz") as fitted:
        fit_error_cm = fitted["fit_error_max"]
    blend = inspect_in_blender(folder / "animation.blend", [0, 41, len(plys) - 1], python=blender_python)
    assert (blend["frame_start"], blend["frame_end"]) == (0, len(plys) - 1)
    assert abs(blend["scene_rate"] - 30000 / 1001) < 1e-4 and blend["key_frames"] == list(range(len(plys)))
    assert len(blend["sound_strips"]) == 1 and blend["sound_strips"][0]["packed"]
    assert blend["sound_strips"][0]["frame_start"] == 0
    fbx = inspect_in_blender(folder / "animation.fbx", PICKS, at_keys=True, python=blender_python)
    assert len(fbx["key_frames"]) == len(plys) and len(fbx["shape_keys"]) == len(blend["shape_keys"])
    for scene, rows in ((blend, [0, 41, len(plys) - 1]), (fbx, [range(len(plys))[pick] for pick in PICKS])):
        for row, frame in enumerate(rows):
            distance = np.linalg.norm(blender_to_rig(scene["world"][row]) - read_ply(plys[frame])[0], axis=1)
            assert distance.max() <= fit_error_cm[frame] + 1e-3
    assert not list(folder.glob(".*"))  # no temporary or backup file left


# --- the ICT Face Model as the example meshes ---------------------------------------------------------------

@pytest.mark.data
def test_speech_to_glb_with_the_ict_face_model_as_example_meshes(repo_root, tiny_run, tmp_path):
    """The tiny run's speech path re-targeted: meshes.examples is the ICT neutral and its 57 expressions."""
    from conftest import data_root

    from talkmesh.io.gltf import find_validator, validate_glb
    from talkmesh.meshik.examples import load_mesh
    from talkmesh.studio.real_rig import ICT_FACE_AREA, read_feature_vertices

    if data_root() is None:
        pytest.skip("no real data (TALKMESH_DATA)")
    ict = data_root() / "meshes/ict-facekit"
    examples = tmp_path / "ict"
    examples.mkdir()
    for path in [ict / "generic_neutral_mesh.obj", *sorted((ict / "expressions").glob("*.obj"))]:
        (examples / path.name).symlink_to(path)
    features = read_feature_vertices(ict, load_mesh(ict / "generic_neutral_mesh.obj")[0], np.arange(*ICT_FACE_AREA))
    feature_file = tmp_path / "ict_features.json"
    feature_file.write_text(json.dumps({"vertices": [int(vertex) for vertex in features]}))
    run = tmp_path / "run"
    shutil.copytree(tiny_run.parent, run, symlinks=True)  # keeps times, so only the ICT-dependent jobs rerun
    folder = run / "results/speech/heldout01"
    targets = [f"results/speech/heldout01/{file}" for file in ("animation.glb", "arkit.csv", "livelinkface.csv")]
    result = subprocess.run(["snakemake", *targets, "-s", str(repo_root / "Snakefile"),
                             "--directory", str(run), "--cores", "2",
                             "--configfile", str(repo_root / "tests/config/tiny.yaml"), "--config",
                             f"meshes={{examples: '{examples}', feature_vertices: '{feature_file}'}}"],
                            capture_output=True, text=True, timeout=1200)
    assert result.returncode == 0, result.stderr[-3000:]
    planned = result.stdout + result.stderr
    assert "rule demo_film_chunk" not in planned and "rule mmm_build" not in planned  # the speech path is reused
    frames = sorted((folder / "meshes").glob("*.ply"))
    assert len(frames) == VideoReader(folder / "face.mp4").frame_count
    assert read_ply(frames[0])[0].shape == (26719, 3)
    header = next(csv.reader((folder / "arkit.csv").open()))
    assert len(header) == 2 + 53 and {"BrowInnerUpLeft", "CheekPuffRight", "JawOpen"} <= set(header)
    assert "TongueOut" not in header and "CheekRaiserLeft" not in header
    assert len(next(csv.reader((folder / "livelinkface.csv").open()))) == 2 + 52 + 9
    fit = json.loads((folder / "blendshape_fit.json").read_text())
    assert fit["frame_count"] == len(frames) and np.isfinite(fit["fit_error_max"])
    if find_validator() is not None:
        assert validate_glb(folder / "animation.glb")["numErrors"] == 0
