"""CI's smoke run: the workflow on the tiny preset, checked file by file against the demo truth."""
import json
import subprocess

import numpy as np
import pytest
from conftest import HELD_OUT

from talkmesh.io.ply import read_ply
from talkmesh.io.video import VideoReader, probe

# tiny_run (the workflow on the tiny preset, run once per test session) is in conftest.py


def test_demo_rig_is_written_as_example_meshes(tiny_run):
    rig = tiny_run / "demo/rig"
    neutral, faces = read_ply(rig / "neutral.ply")
    expressions = sorted(path.stem for path in rig.glob("*.ply") if path.stem != "neutral")
    assert len(expressions) >= 20 and "jawOpen" in expressions
    for name in ("jawOpen", "eyeBlink_L"):
        vertices, shape_faces = read_ply(rig / f"{name}.ply")
        assert vertices.shape == neutral.shape and np.array_equal(shape_faces, faces)
    features = json.loads((rig / "feature_vertices.json").read_text())
    assert len(features["vertices"]) == 48 and max(features["vertices"]) < len(neutral)
    assert set(json.loads((rig / "regions.json").read_text())) == {"lips", "left_eye", "right_eye", "mouth", "face"}


def test_corpus_video_matches_its_truth_and_audio(tiny_run):
    demo = tiny_run / "demo"
    with np.load(demo / "truth/corpus.npz") as truth:
        frame_count, fps = len(truth["weights"]), float(truth["fps"])
        assert truth["vertices"].shape[0] == truth["points"].shape[0] == truth["homography"].shape[0] == frame_count
        first_points = truth["points"][0]
    reader = VideoReader(demo / "corpus.mp4")
    assert reader.frame_count == frame_count
    assert reader.size == (320, 240)
    assert abs(reader.fps - 30000 / 1001) < 1e-6 and abs(fps - 30000 / 1001) < 1e-9
    info = probe(demo / "corpus.mp4")
    assert info["video"]["codec"] == "h264" and info["audio"]["codec"] == "aac"
    assert abs(info["video"]["duration_s"] - info["audio"]["duration_s"]) < 1 / fps
    assert 8 <= frame_count / fps <= 14  # the preset asks for about 10 s
    clicks = json.loads((demo / "points.json").read_text())
    assert np.abs(np.array(clicks["points"]) - first_points).max() < 1e-3
    assert len((demo / "corpus.txt").read_text().strip().splitlines()) >= 2
    assert (demo / "contact_sheet.png").stat().st_size > 10_000


def test_held_out_sentences_are_not_in_the_corpus(tiny_run):
    demo = tiny_run / "demo"
    corpus = set((demo / "corpus.txt").read_text().splitlines())
    held_out = sorted((demo / "heldout").iterdir())
    assert [folder.name for folder in held_out] == HELD_OUT
    for folder in held_out:
        assert folder.joinpath("transcript.txt").read_text().strip() not in corpus
        info = probe(folder / "video.mp4")
        assert abs(info["video"]["duration_s"] - info["audio"]["duration_s"]) < 1 / 29.97
        with np.load(demo / "truth/heldout" / f"{folder.name}.npz") as truth:
            assert len(truth["weights"]) == VideoReader(folder / "video.mp4").frame_count


def test_no_chunk_or_scratch_file_is_left_behind(tiny_run):
    leftovers = [path for path in tiny_run.rglob("*") if (path.name.startswith(".") and path.name != ".snakemake_timestamp") or "film" in path.parts]
    assert [path for path in leftovers if path.is_file()] == []


def test_corpus_stages_run_and_are_measured(tiny_run):
    corpus = tiny_run / "corpus"
    info = json.loads((corpus / "info.json").read_text())
    assert info["analysis_size"] == [320, 240] and info["frame_count"] > 200
    assert abs(info["fps"] - 30000 / 1001) < 1e-6
    assert (corpus / "alignment.TextGrid").read_text().count('name = "phones"') == 1
    labels = (corpus / "frame_phones.tsv").read_text().splitlines()
    assert len(labels) == info["frame_count"] + 1
    with np.load(corpus / "head_motion.npz") as motion:
        assert motion["homographies"].shape == (info["frame_count"], 3, 3)
    assert len(list((corpus / "flow").glob("*.exr"))) == 4
    metrics = {name: json.loads((tiny_run / f"metrics/{name}.json").read_text()) for name in ("align", "stabilize", "flow")}
    assert metrics["stabilize"]["corner_error_mean_px"] < metrics["stabilize"]["unstabilized_corner_error_mean_px"]
    assert metrics["flow"]["warp_back_residual_mean_grey"] < metrics["flow"]["no_flow_residual_mean_grey"]
    assert metrics["align"]["word_boundaries_within_40ms"] > 0.6
    for utterance in HELD_OUT:
        assert (tiny_run / f"speech/{utterance}/alignment.TextGrid").exists()


def planned_rules(repo_root, folder, *overrides, configfiles=()):
    """The rules a dry run would execute, from snakemake's job table (``configfiles`` override the tiny preset;
    they keep their values' types, which ``--config`` turns into strings)."""
    result = subprocess.run(["snakemake", "all", "-n", "-s", str(repo_root / "Snakefile"), "--directory", str(folder),
                             "--cores", "2", "--configfile", str(repo_root / "tests/config/tiny.yaml"),
                             *map(str, configfiles), *(["--config", *overrides] if overrides else [])],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stderr[-2000:]
    table = result.stdout.split("Job stats:")[-1].split("Reasons:")[0] if "Job stats:" in result.stdout else ""
    return {line.split()[0] for line in table.splitlines()[3:] if line.split() and line.split()[0] not in ("total",)}


def test_a_stabilize_edit_reruns_stabilize_and_what_follows_only(repo_root, tiny_run):
    planned = planned_rules(repo_root, tiny_run.parent, "stabilize={method: dis_fast}")
    assert {"stabilize", "flow", "metrics_corpus"} <= planned
    assert not planned & {"digitize", "align_corpus", "demo_record_corpus", "demo_film_chunk"}


def test_a_flow_edit_reruns_flow_and_metrics_only(repo_root, tiny_run):
    planned = planned_rules(repo_root, tiny_run.parent, "flow={method: farneback}")
    assert {"flow", "metrics_corpus"} <= planned
    assert not planned & {"digitize", "align_corpus", "stabilize"}


def test_an_unreadable_corpus_video_stops_with_its_name_and_leaves_nothing(repo_root, tmp_path):
    bad = tmp_path / "not a video.mp4"
    bad.write_text("this is text, not a video")
    transcript = tmp_path / "words.txt"
    transcript.write_text("hello world\n")
    result = subprocess.run(["snakemake", "results/corpus/info.json", "-s", str(repo_root / "Snakefile"),
                             "--directory", str(tmp_path), "--cores", "1", "--config",
                             f"corpus={{video: '{bad}', transcript: '{transcript}'}}"], capture_output=True, text=True)
    assert result.returncode != 0
    assert "not a video.mp4" in result.stdout + result.stderr
    assert not any((tmp_path / "results/corpus").glob("*")) if (tmp_path / "results/corpus").exists() else True


@pytest.mark.data
def test_the_studio_films_the_ict_face_model_as_its_rig(repo_root, tmp_path):
    from conftest import data_root

    if data_root() is None:
        pytest.skip("no real data (TALKMESH_DATA)")
    settings = tmp_path / "ict.yaml"
    settings.write_text(f"demo: {{seed: 0, seconds: 3, width: 320, height: 240, held_out: 1, supersample: 1, "
                        f"film_chunks: 1, rig: '{data_root() / 'meshes/ict-facekit'}'}}\n")
    result = subprocess.run(["snakemake", "demo", "-s", str(repo_root / "Snakefile"), "--directory", str(tmp_path),
                             "--cores", "2", "--configfile", str(settings)], capture_output=True, text=True, timeout=900)
    assert result.returncode == 0, result.stderr[-3000:]
    rig = tmp_path / "results/demo/rig"
    expressions = {path.stem for path in rig.glob("*.ply")} - {"neutral"}
    assert len(expressions) >= 20 and {"jawOpen", "eyeBlink_L", "mouthFunnel"} <= expressions
    with np.load(tmp_path / "results/demo/truth/corpus.npz") as truth:
        frames = len(truth["weights"])
        assert truth["vertices"].shape[1] == 26719
    assert VideoReader(tmp_path / "results/demo/corpus.mp4").frame_count == frames


def test_drive_gives_one_mesh_per_frame_of_each_held_out_render(tiny_run):
    for name in HELD_OUT:
        frame_count = VideoReader(tiny_run / f"demo/heldout/{name}/video.mp4").frame_count
        meshes = sorted((tiny_run / f"drive/{name}/meshes").glob("*.ply"))
        assert len(meshes) == frame_count and meshes[0].name == "000000.ply"
        first, faces = read_ply(meshes[0])
        last, last_faces = read_ply(meshes[-1])
        assert np.array_equal(faces, last_faces) and np.isfinite(last).all()
        with np.load(tiny_run / f"drive/{name}/track.npz") as track:
            assert track["points"].shape == (frame_count, 48, 2)
    track = json.loads((tiny_run / "metrics/track.json").read_text())
    assert track["point_error_mean_px"] < 5.0  # measured 0.58 px at this preset's 320x240
    meshik = json.loads((tiny_run / "metrics/meshik.json").read_text())
    assert meshik["lip_vertex_error_percent"] < meshik["neutral_baseline_lip_vertex_error_percent"]
    assert np.isfinite(meshik["mean_viseme_baseline_lip_vertex_error_percent"])


def test_speech_path_gives_a_face_video_and_one_mesh_per_frame(tiny_run):
    mmm = json.loads((tiny_run / "metrics/mmm.json").read_text())
    assert mmm["analysis_psnr_test_mean_db"] > 25  # measured 30.1 dB at this preset
    for name in HELD_OUT:
        speech = tiny_run / f"speech/{name}"
        info = probe(speech / "face.mp4")
        assert info["video"]["codec"] == "h264" and info["audio"]["codec"] == "aac"
        assert abs(info["video"]["duration_s"] - info["audio"]["duration_s"]) < 1 / 29.97
        frame_count = VideoReader(speech / "face.mp4").frame_count
        assert VideoReader(speech / "mouth.mkv").frame_count == frame_count
        assert len(list((speech / "meshes").glob("*.ply"))) == frame_count
        with np.load(speech / "weights.npz") as weights:  # synthesized from the phones (speech_from: corpus_animation)
            assert weights["weights"].shape[0] == frame_count
    with np.load(tiny_run / "corpus/weights.npz") as corpus:  # the corpus video's own animation
        assert len(corpus["weights"]) == VideoReader(tiny_run / "corpus/frames.mkv").frame_count
    speech = json.loads((tiny_run / "metrics/speech.json").read_text())
    assert speech["lip_vertex_error_percent"] < speech["neutral_baseline_lip_vertex_error_percent"]


def test_every_animation_is_exported_for_animation_tools(tiny_run):
    from talkmesh.io.gltf import find_validator, validate_glb
    from talkmesh.io.usd import read_usd_points, validate_usd

    for kind in ("speech", "drive"):
        folder = tiny_run / f"{kind}/heldout01"
        frames = sorted((folder / "meshes").glob("*.ply"))
        assert validate_usd(folder / "animation.usdc") == []
        points, fps = read_usd_points(folder / "animation.usdc", [2])
        assert np.array_equal(points[0], read_ply(frames[2])[0].astype(np.float32))
        assert abs(fps - VideoReader(tiny_run / f"demo/heldout/heldout01/video.mp4").fps) < 1e-3
        fit = json.loads((folder / "blendshape_fit.json").read_text())
        assert fit["frame_count"] == len(frames)
        if find_validator() is not None:
            assert validate_glb(folder / "animation.glb")["numErrors"] == 0
        rows = (folder / "arkit.csv").read_text().splitlines()
        assert rows[0].startswith("Timecode,BlendShapeCount,EyeBlinkLeft") and len(rows) == len(frames) + 1
    timeline = (tiny_run / "speech/heldout01/timeline.tsv").read_text().splitlines()
    assert timeline[0] == "tier\tstart_s\tend_s\tlabel" and any(line.startswith("viseme\t") for line in timeline)


def test_a_trajectory_edit_reruns_training_and_synthesis_not_the_corpus_analysis(repo_root, tiny_run, tmp_path):
    settings = tmp_path / "trajectory.yaml"
    settings.write_text("mmm:\n  trajectory:\n    order: 1\n    closure_weight: 1\n")
    planned = planned_rules(repo_root, tiny_run.parent, configfiles=[settings])
    assert {"mmm_train", "synthesize_mouth", "synthesize_mouth_viseme_lookup", "metrics_speech_video",
            "speech_train", "speech_meshes"} <= planned
    assert not planned & {"mmm_build", "mmm_analyze", "flow", "stabilize", "digitize", "align_corpus",
                          "align_utterance", "track_corpus", "meshik_corpus"}


def test_speech_from_the_face_video_solves_meshik_on_its_tracked_points(repo_root, tiny_run):
    planned = planned_rules(repo_root, tiny_run.parent, "meshik={speech_from: face_video}")
    assert {"meshik", "metrics_animation"} <= planned
    assert not planned & {"speech_meshes", "speech_train", "track_speech", "track_drive", "synthesize_mouth"}


def test_synthesized_mouths_are_measured_against_the_true_renders_beside_the_baseline(tiny_run):
    for name in HELD_OUT:
        figures = json.loads((tiny_run / f"speech/{name}/mmm_metrics.json").read_text())
        synthesized = VideoReader(tiny_run / f"speech/{name}/mouth.mkv").frame_count  # the alignment's length
        assert VideoReader(tiny_run / f"speech/{name}/mouth_viseme_lookup.mkv").frame_count == synthesized
        true_render = VideoReader(tiny_run / f"demo/heldout/{name}/video.mp4").frame_count
        assert figures["frames"] == min(synthesized, true_render) and figures["frames"] > 0.9 * true_render
    video = json.loads((tiny_run / "metrics/speech_video.json").read_text())
    for method in ("trajectory", "viseme_lookup"):
        for measure in ("mouth_psnr_db", "mouth_ssim", "lip_landmark_error_percent", "closures_closed_fraction",
                        "lag_frames_max_abs"):
            assert np.isfinite(video[f"{method}_{measure}"])
    # measured at this preset (10 s of corpus, 2 sentences): 25.1 dB against the baseline's 22.9, 2.7% of the mouth
    # width, no lag, 13 closures
    assert video["trajectory_mouth_psnr_db"] > video["viseme_lookup_mouth_psnr_db"] + 0.5
    assert video["trajectory_mouth_ssim"] > video["viseme_lookup_mouth_ssim"]
    assert video["trajectory_lip_landmark_error_percent"] < 5.0
    assert video["trajectory_lag_frames_max_abs"] <= 1 and video["closures"] >= 10
