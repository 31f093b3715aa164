"""`talkmesh animate`: one more line of speech from a finished run's model, the workflow's numbers without the
workflow; its bad inputs; the example weights taken as the glTF's and ARKit's curves instead of a fit."""
import csv
import shutil
import subprocess
import sys

import numpy as np
import pytest
import soundfile
from conftest import real_data

from talkmesh.cli import animate as command
from talkmesh.cli.main import main
from talkmesh.core.errors import InputError
from talkmesh.export.blendshapes import blendshape_basis, export_glb_weights, fit_blend_weights
from talkmesh.io.gltf import read_glb
from talkmesh.io.ply import read_ply


def run(arguments, capsys):
    """The command in this process: exit status, stdout, stderr."""
    status = main([str(argument) for argument in arguments])
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def leftovers(folder):
    """Hidden partial folders or files the command left in ``folder``."""
    return [path.name for path in folder.iterdir() if path.name.startswith(".")]


# --- without a run --------------------------------------------------------------------------------------------

def test_help_gives_a_description_the_usage_and_every_option_with_its_default():
    result = subprocess.run([sys.executable, "-m", "talkmesh.cli.main", "animate", "--help"], capture_output=True,
                            text=True, timeout=60, check=False)
    assert result.returncode == 0
    text = " ".join(result.stdout.split())
    assert text.startswith("usage: talkmesh animate") and "MODEL (AUDIO | --batch LINES.tsv)" in text
    assert "3D facial animation of a line of speech" in text
    for option, default in (("--transcript", "none, the words are recognized"), ("--format", "glb,arkit"),
                            ("--out", "the audio file's name"), ("--batch", "default: none")):
        assert option in text and default in text, option
    assert "meshik/speech_model.npz" in text and "animation.glb" in text and "livelinkface.csv" in text


def test_formats_are_checked_and_kept_in_order():
    assert command.parse_formats("glb, ARKIT,glb") == ("glb", "arkit")
    with pytest.raises(InputError, match=r"--format: fbx is not a format.*glb, usd, arkit, livelink, timeline, ply"):
        command.parse_formats("glb,fbx")


def test_a_batch_file_gives_paths_beside_it_and_transcripts_as_text_or_file(tmp_path):
    (tmp_path / "lines").mkdir()
    (tmp_path / "lines/one.txt").write_text("hello there\n")
    batch = tmp_path / "lines/batch.tsv"
    batch.write_text("# audio, transcript\none.wav\tone.txt\n/abs/two.flac\tgood morning\nthree.wav\n\n"
                     "sub/one.wav\t\n")
    lines = command.read_batch(batch)
    assert [(number, str(audio)) for number, audio, _ in lines] == [
        (2, str(tmp_path / "lines/one.wav")), (3, "/abs/two.flac"), (4, str(tmp_path / "lines/three.wav")),
        (6, str(tmp_path / "lines/sub/one.wav"))]
    assert [transcript for _, _, transcript in lines] == [tmp_path / "lines/one.txt", "good morning", None, None]
    folders = command.batch_out_folders(lines, tmp_path / "out")
    assert [folder.name for folder in folders] == ["one-2", "two", "three", "one-6"]
    (tmp_path / "empty.tsv").write_text("# nothing\n")
    with pytest.raises(InputError, match=r"empty\.tsv: lists no utterance"):
        command.read_batch(tmp_path / "empty.tsv")


def test_an_incomplete_model_folder_is_refused_naming_the_file_and_nothing_is_written(tmp_path, capsys):
    model = tmp_path / "results"
    (model / "meshik").mkdir(parents=True)
    np.savez(model / "meshik/examples.npz", names=np.array(["a"]))
    audio = tmp_path / "line.wav"
    soundfile.write(audio, np.zeros(1600), 16000)
    status, _, err = run(["animate", model, audio, "-t", "hello", "-o", tmp_path / "out"], capsys)
    assert status == 2
    assert "meshik/speech_model.npz: is missing: the model folder is incomplete" in err and "fix: point at" in err
    assert not (tmp_path / "out").exists() and not leftovers(tmp_path)


def test_known_weights_are_what_a_fit_finds_where_the_fit_is_exact(tmp_path):
    # independent offsets and weights inside [0, 1]: the bounded fit of the blended meshes is exact, and finds
    # the weights that made them; the glTF written from the weights carries them (float32)
    rng = np.random.default_rng(3)
    vertices = rng.normal(size=(6, 40, 3))
    faces = np.array([[0, 1, 2], [1, 2, 3], [3, 4, 5]])
    names = ["neutral", "jawOpen", "mouthClose", "eyeBlink_L", "mouthSmile_L", "browInnerUp"]
    examples = tmp_path / "examples.npz"
    np.savez(examples, names=np.array(names), vertices=vertices, faces=faces, reference=np.int64(0))
    weights = np.column_stack([np.zeros(30), rng.uniform(0.05, 0.95, size=(30, 5))])
    meshes = vertices[0] + np.tensordot(weights, vertices - vertices[0], axes=1)
    basis = blendshape_basis(names, vertices, faces, 0)
    fitted, fit_error = fit_blend_weights(meshes, basis.neutral, basis.offsets)
    assert fit_error["max"].max() < 1e-9
    np.testing.assert_allclose(fitted, weights[:, 1:], rtol=0, atol=1e-6)
    figures = export_glb_weights(tmp_path / "face.glb", examples, weights, 30, weights_path=tmp_path / "w.npz")
    assert figures == {"fit_error_max": 0.0, "fit_error_mean": 0.0, "frame_count": 30}
    np.testing.assert_allclose(read_glb(tmp_path / "face.glb")["weights"], fitted, rtol=0, atol=1e-6)
    with np.load(tmp_path / "w.npz") as saved:
        np.testing.assert_array_equal(saved["weights"], weights[:, 1:])
        assert list(saved["names"]) == names[1:]


@pytest.mark.data
def test_the_aligner_loaded_once_aligns_each_utterance_as_a_new_process_would():
    from talkmesh.corpus import align as aligner

    first, second = real_data("speech", "pocketsphinx", "goforward.wav"), real_data("speech", "lhotse",
                                                                                   "LJ002-0020.wav")

    def timing(path, transcript):
        result = aligner.align(path, transcript=transcript)
        return [(segment.label, segment.start_s, segment.end_s) for segment in result.words + result.phones]

    aligner._DECODERS.clear()
    fresh = timing(second, None)
    aligner._DECODERS.clear()
    timing(first, "go forward ten meters")
    timing(first, None)
    assert timing(second, None) == fresh  # the recognizer and the aligner, after other utterances
    assert set(aligner._DECODERS) == {"align", "recognize"}


# --- on the tiny run: the workflow's files for the same utterance --------------------------------------------

@pytest.fixture(scope="module")
def animated(tiny_run, tmp_path_factory):
    """heldout01 through the command, every format: (its output folder, the workflow's folder of it)."""
    out = tmp_path_factory.mktemp("animate") / "heldout01"
    status = main(["animate", str(tiny_run), str(tiny_run / "demo/heldout/heldout01/audio.wav"), "--transcript",
                   str(tiny_run / "demo/heldout/heldout01/transcript.txt"), "--format",
                   "glb,usd,arkit,livelink,timeline,ply", "-o", str(out), "--quiet"])
    assert status == 0
    return out, tiny_run / "speech/heldout01"


def test_the_command_writes_the_workflow_s_numbers_for_the_same_utterance(animated):
    out, workflow = animated
    mine, theirs = read_glb(out / "animation.glb"), read_glb(workflow / "animation.glb")
    plys = sorted((workflow / "meshes").glob("*.ply"))
    assert len(mine["times_s"]) == len(theirs["times_s"]) == len(plys)  # the same frames
    np.testing.assert_allclose(mine["times_s"], np.arange(len(plys)) * 1001 / 30000, rtol=0, atol=1e-6)
    np.testing.assert_allclose(mine["weights"], theirs["weights"], rtol=0, atol=1e-6)
    assert mine["target_names"] == theirs["target_names"]
    for name in ("arkit.csv", "livelinkface.csv", "timeline.tsv", "timeline.json", "alignment.TextGrid"):
        assert (out / name).read_text() == (workflow / name).read_text(), name
    assert [path.name for path in sorted((out / "meshes").glob("*.ply"))] == [path.name for path in plys]
    for path in plys:
        assert (out / "meshes" / path.name).read_bytes() == path.read_bytes()
    from talkmesh.io.usd import read_usd_points

    frames = [0, len(plys) // 2, len(plys) - 1]
    points, fps = read_usd_points(out / "animation.usdc", frames)
    workflow_points, workflow_fps = read_usd_points(workflow / "animation.usdc", frames)
    assert fps == workflow_fps and all(np.array_equal(a, b) for a, b in zip(points, workflow_points))
    assert not leftovers(out.parent)


def test_the_workflow_s_glb_and_arkit_curves_are_the_example_weights_not_a_fit(tiny_run):
    folder = tiny_run / "speech/heldout01"
    with np.load(tiny_run / "meshik/examples.npz") as examples:
        reference = int(examples["reference"])
    with np.load(folder / "weights.npz") as synthesized, np.load(folder / "blendshape_weights.npz") as exported:
        own = np.delete(synthesized["weights"], reference, axis=1)
        np.testing.assert_array_equal(exported["weights"], np.clip(own, 0, 1))  # clipped, as tools hold them
        fit_error = exported["fit_error_max"]
        assert (fit_error[(own >= 0).all(axis=1) & (own <= 1).all(axis=1)] == 0).all()  # no fit, only the clip
        names = [str(name) for name in exported["names"]]
        jaw = exported["weights"][:, names.index("jawOpen")]
    rows = list(csv.DictReader((folder / "arkit.csv").open()))
    np.testing.assert_allclose([float(row["JawOpen"]) for row in rows], np.clip(jaw, 0, 1), rtol=0, atol=1e-8)
    mesh = read_ply(sorted((folder / "meshes").glob("*.ply"))[len(rows) // 2])[0]
    glb = read_glb(folder / "animation.glb")
    blended = glb["neutral"] + np.tensordot(glb["weights"][len(rows) // 2], glb["targets"], axes=1)
    middle = len(rows) // 2  # the glTF's blend is the PLY mesh (metres in the file) but for what the clip moves
    assert np.linalg.norm(blended / 0.01 - mesh, axis=1).max() <= fit_error[middle] + 1e-4


def test_a_whole_process_from_the_shell_with_the_transcript_as_text(tiny_run, tmp_path):
    text = (tiny_run / "demo/heldout/heldout02/transcript.txt").read_text().strip()
    result = subprocess.run([sys.executable, "-m", "talkmesh.cli.main", "animate", str(tiny_run),
                             str(tiny_run / "demo/heldout/heldout02/audio.wav"), "-t", text, "-o",
                             str(tmp_path / "line")], capture_output=True, text=True, timeout=300, check=False)
    assert result.returncode == 0, result.stderr
    assert sorted(path.name for path in (tmp_path / "line").iterdir()) == ["alignment.TextGrid", "animation.glb",
                                                                           "arkit.csv"]
    assert (tmp_path / "line/arkit.csv").read_text() == (tiny_run / "speech/heldout02/arkit.csv").read_text()
    assert "line: alignment.TextGrid, animation.glb, arkit.csv" in result.stdout


def test_a_batch_loads_the_model_once_and_a_bad_line_fails_alone(tiny_run, tmp_path, capsys, monkeypatch):
    loads = []
    load_model = command.load_model
    monkeypatch.setattr(command, "load_model", lambda folder: loads.append(folder) or load_model(folder))
    held_out = tiny_run / "demo/heldout"
    soundfile.write(tmp_path / "silent.wav", np.zeros(16000), 16000)
    text = (held_out / "heldout02/transcript.txt").read_text().strip()
    (tmp_path / "lines.tsv").write_text(f"{held_out / 'heldout01/audio.wav'}\t{held_out / 'heldout01/transcript.txt'}\n"
                                        f"silent.wav\tnothing at all\n{held_out / 'heldout02/audio.wav'}\t{text}\n")
    status, out, err = run(["animate", tiny_run, "--batch", tmp_path / "lines.tsv", "-o", tmp_path / "out"], capsys)
    assert status == 1 and len(loads) == 1
    assert "lines.tsv line 2" in err and "silent.wav: is silent" in err
    assert sorted(path.name for path in (tmp_path / "out").iterdir()) == ["audio-1", "audio-3"]
    assert "2 of 3 lines animated" in out
    for folder, name in (("audio-1", "heldout01"), ("audio-3", "heldout02")):
        assert (tmp_path / "out" / folder / "arkit.csv").read_text() == (
            tiny_run / "speech" / name / "arkit.csv").read_text()


def bad_audio(tmp_path):
    (tmp_path / "broken.wav").write_bytes(b"RIFF\x10\x00\x00\x00WAVEfmt not really")
    return tmp_path / "broken.wav"


def silent_audio(tmp_path):
    soundfile.write(tmp_path / "quiet.flac", np.zeros(8000), 16000)
    return tmp_path / "quiet.flac"


@pytest.mark.parametrize("case", ["unreadable audio", "silent audio", "empty transcript", "missing model file",
                                  "model of another version", "no phone models of the corpus speaker"])
def test_bad_input_names_the_file_and_the_fix_and_writes_nothing(case, tiny_run, tmp_path, capsys):
    model, audio, transcript = tiny_run, tiny_run / "demo/heldout/heldout01/audio.wav", "hello"
    options = []
    if case == "no phone models of the corpus speaker":  # the demo run has text transcripts: none are made
        options, where = ["--corpus-speaker"], "speaker_aligner.npz: does not exist"
    elif case == "unreadable audio":
        audio, where = bad_audio(tmp_path), "broken.wav: "
    elif case == "silent audio":
        audio, where = silent_audio(tmp_path), "quiet.flac: is silent"
    elif case == "empty transcript":
        (tmp_path / "words.txt").write_text(" ... \n")
        transcript, where = tmp_path / "words.txt", "words.txt: has no words"
    else:
        model = tmp_path / "model"
        for name in command.MODEL_FILES.values():
            (model / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy(tiny_run / name, model / name)
        if case == "missing model file":
            (model / "corpus/weights.npz").unlink()
            where = "corpus/weights.npz: is missing"
        else:
            np.savez(model / "meshik/speech_model.npz", means=np.zeros((3, 4)))  # an older layout of the model
            where = "speech_model.npz: holds no phoneme models"
    status, _, err = run(["animate", model, audio, "-t", transcript, "-o", tmp_path / "out", *options], capsys)
    assert status == 2 and where in err and "; fix: " in err, err
    assert not (tmp_path / "out").exists() and not leftovers(tmp_path)


def test_a_failed_line_leaves_an_earlier_output_folder_as_it_was(tiny_run, tmp_path, capsys):
    out = tmp_path / "out"
    status, _, _ = run(["animate", tiny_run.parent, tiny_run / "demo/heldout/heldout01/audio.wav", "-t",
                        tiny_run / "demo/heldout/heldout01/transcript.txt", "-o", out, "-q"], capsys)
    assert status == 0  # the run's folder (holding results/) is taken for its results/ folder
    before = {path.name: path.read_bytes() for path in out.iterdir()}
    status, _, err = run(["animate", tiny_run, silent_audio(tmp_path), "-t", "hello", "-o", out], capsys)
    assert status == 2 and "quiet.flac: is silent" in err
    assert {path.name: path.read_bytes() for path in out.iterdir()} == before and not leftovers(tmp_path)


def test_a_speech_model_that_reads_the_audio_hears_the_line_s_own_audio(tiny_run, tmp_path, capsys):
    """A phone window trained with the corpus's audio (the GRID preset's choice) animates a new line from its
    audio too: the weights are the model's for that audio's features, not for the phones alone."""
    from talkmesh.core.settings import TrajectorySettings
    from talkmesh.io.textgrid import read_frame_labels
    from talkmesh.meshik.speech import blend_meshes, speech_weights
    from talkmesh.mmm import audio_features, synthesis
    from talkmesh.mmm.phone_window import read_speech_model

    model = tmp_path / "model"
    for name in command.MODEL_FILES.values():
        (model / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(tiny_run / name, model / name)
    settings = TrajectorySettings(model="phone_window", iterations=5, audio_window_s=0.08)
    synthesis.train_weights(tiny_run / "corpus/weights.npz", tiny_run / "corpus/frame_phones.tsv",
                            model / "meshik/speech_model.npz", settings, audio_path=tiny_run / "corpus/audio.wav")
    with np.load(model / "meshik/speech_model.npz") as arrays:
        speech_model = read_speech_model(arrays, "speech_model.npz")
    assert speech_model.reads_audio
    audio = tiny_run / "demo/heldout/heldout01/audio.wav"
    out = tmp_path / "line"
    status, _, err = run(["animate", model, audio, "--transcript", tiny_run / "demo/heldout/heldout01/transcript.txt",
                          "--format", "ply", "-o", out, "--quiet"], capsys)
    assert status == 0, err
    labels = read_frame_labels(tiny_run / "speech/heldout01/frame_phones.tsv")  # the workflow's alignment of it
    meshes = sorted((out / "meshes").glob("*.ply"))
    assert len(meshes) == len(labels)
    prepared = dict(np.load(model / "meshik/examples.npz"))
    with np.load(model / "corpus/weights.npz") as corpus:
        corpus_weights = corpus["weights"]
    corpus_labels = read_frame_labels(model / "corpus/frame_phones.tsv")
    weights = speech_weights(prepared, speech_model, labels, corpus_weights, corpus_labels, fps=command.SPEECH_FPS,
                             audio_path=audio)
    middle = len(meshes) // 2
    np.testing.assert_allclose(read_ply(meshes[middle])[0], blend_meshes(prepared, weights[middle:middle + 1])[0],
                               atol=1e-5)
    features = audio_features.speech_features(audio, len(labels), command.SPEECH_FPS)
    silent = speech_model.predict(labels, command.SPEECH_FPS, audio=np.zeros_like(features))
    assert np.abs(speech_model.predict(labels, command.SPEECH_FPS, audio=features) - silent).max() > 1e-3  # it hears
