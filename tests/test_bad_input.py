"""The bad-input sweep: every input a user gives (the config, corpus and drive videos, utterance audio and
transcripts, example meshes and feature vertices, tracking points) fed a catalogue of bad values. Each must stop
with an InputError (or Snakemake's own error for a missing file) that names the file or setting, and leave
nothing that looks finished. The file readers are also fuzzed with hypothesis, in bounded time."""
import json
import math
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from talkmesh.core.errors import InputError
from talkmesh.io.video import run_ffmpeg

FUZZ = settings(max_examples=100, deadline=1000, suppress_health_check=[HealthCheck.function_scoped_fixture],
                derandomize=True)


def assert_names(error, *parts):
    message = str(error.value)
    for part in parts:
        assert str(part) in message, message
    assert "fix:" in message, message


def written_besides_logs(run):
    """Files a failed run left under results/, the job logs (which tell why it failed) aside."""
    results = Path(run) / "results"
    return [str(path) for path in results.rglob("*") if path.is_file() and path.relative_to(results).parts[0] != "logs"]


def files_in(folder):
    return sorted(path.name for path in Path(folder).rglob("*") if path.is_file())


# --- the config --------------------------------------------------------------------------------------

def merged_config(repo_root, **sections):
    config = yaml.safe_load((repo_root / "config.yaml").read_text())
    tiny = yaml.safe_load((repo_root / "tests/config/tiny.yaml").read_text())
    for source in (tiny, sections):
        for key, value in source.items():
            if isinstance(value, dict) and isinstance(config.get(key), dict) and key not in ("utterances", "drive"):
                config[key] = {**config[key], **value}
            else:
                config[key] = value
    return config


BAD_CONFIGS = [  # (override, the dotted key the message must name)
    ({"flow": {"chunks": "four"}}, "flow.chunks"),
    ({"flow": {"chunks": 0}}, "flow.chunks"),
    ({"flow": {"chunkz": 4}}, "flow.chunkz"),
    ({"mmm": {"prototypes": 2.5}}, "mmm.prototypes"),
    ({"meshik": {"space": "cubic"}}, "meshik.space"),
    ({"meshik": {"smoothing": 3}}, "meshik.smoothing"),
    ({"meshik": {"weight_bounds": [0]}}, "meshik.weight_bounds"),
    ({"meshik": {"drive": {"weight_bounds": "yes"}}}, "meshik.drive.weight_bounds"),
    ({"meshik": {"drive": {"constraint_wieght": 1}}}, "meshik.drive.constraint_wieght"),
    ({"meshik": {"point_weights": {"lip_inner_right_corner": -1}}}, "meshik.point_weights"),
    ({"meshik": {"drive": {"point_weights": {"inner_corner": 0}}}}, "meshik.drive.point_weights"),
    ({"meshik": {"constraint_weight": None, "point_weights": {"nose_tip": 0.5}}}, "meshik.point_weights"),
    ({"meshik": {"speech_from": "video"}}, "meshik.speech_from"),
    ({"meshik": {"corpus": {"smoothing": -1}}}, "meshik.corpus.smoothing"),
    # hard handles for the corpus animation, with point weights that need soft ones (the tiny preset's drive
    # block has none: they come from the section)
    ({"meshik": {"corpus": {"constraint_weight": None}}}, "meshik.point_weights"),
    ({"meshik": {"corpus": {"constraint_weight": None, "point_weights": {"chin": 0}}}}, "meshik.corpus.point_weights"),
    ({"tracking": {"field_of_view_deg": 200}}, "tracking.field_of_view_deg"),
    ({"tracking": {"field_of_view_deg": "wide"}}, "tracking.field_of_view_deg"),
    ({"meshes": {"simplify_to": -1}}, "meshes.simplify_to"),
    ({"corpus": {"video": 12, "transcript": None}}, "corpus.video"),
    ({"demo": {"seconds": -5}}, "demo.seconds"),
    ({"demo": {"seconds": 1e9}}, "demo.seconds"),
    ({"demo": {"width": 100000}}, "demo.width"),  # a huge frame size
    ({"demo": {"height": 3}}, "demo.height"),
    ({"stabilize": {"size": [100000, 100000]}}, "stabilize.size"),
    ({"stabilize": {"size": [320]}}, "stabilize.size"),
    ({"stabilize": {"mask": [1, 2]}}, "stabilize.mask"),
    ({"utterances": ["speech.wav"]}, "utterances"),
    ({"utterances": {"take1": {"audio": 5}}}, "utterances.take1.audio"),
    ({"utterances": {"take1": {"transcript": "hello"}}}, "utterances.take1"),
    ({"drive": {"clip": {"video": "a.mp4", "fps": 30}}}, "drive.clip.fps"),
    ({"tracking": {"points": None, "corrections": {"clip": {"first": []}}}}, "tracking.corrections.clip"),
]

ESCAPING_NAMES = ["../x", "../../etc/x", "/tmp/x", "a/b", "..", ".hidden", "take 1", ""]


@pytest.mark.parametrize("override, key", BAD_CONFIGS, ids=[key for _, key in BAD_CONFIGS])
def test_a_wrong_config_value_names_its_key(repo_root, override, key):
    from talkmesh.core.settings import validate_config

    with pytest.raises(InputError) as error:
        validate_config(merged_config(repo_root, **override), repo_root / "workflow/schemas/config.schema.yaml")
    assert_names(error, f"config key {key}")


@pytest.mark.parametrize("section, entry", [("utterances", {"audio": "speech.wav"}), ("drive", {"video": "a.mp4"})])
@pytest.mark.parametrize("name", ESCAPING_NAMES)
def test_a_name_that_would_write_outside_results_is_refused(repo_root, section, entry, name):
    from talkmesh.core.settings import validate_config

    with pytest.raises(InputError) as error:
        validate_config(merged_config(repo_root, **{section: {name: entry}}),
                        repo_root / "workflow/schemas/config.schema.yaml")
    assert_names(error, f"config key {section}", repr(name), "becomes a folder under results/")


def snakemake(repo_root, folder, target, *config):
    command = ["snakemake", target, "-s", str(repo_root / "Snakefile"), "--directory", str(folder), "--cores", "1",
               "--configfile", str(repo_root / "tests/config/tiny.yaml")]
    command += ["--config", *config] if config else []
    return subprocess.run(command, capture_output=True, text=True, timeout=600)


def test_a_bad_config_stops_snakemake_before_anything_is_written(repo_root, tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    result = snakemake(repo_root, run, "all", "flow={chunks: four}")
    assert result.returncode != 0 and "config key flow.chunks" in result.stderr
    result = snakemake(repo_root, run, "all", "utterances={'../x': {audio: speech.wav}}")
    assert result.returncode != 0 and "config key utterances" in result.stderr and "'../x'" in result.stderr
    # nothing in the run folder but Snakemake's own log of the attempt, nothing beside it
    assert [path.relative_to(run).parts[:2] for path in run.rglob("*") if path.is_file()] == [(".snakemake", "log")] * 2
    assert [path.name for path in tmp_path.iterdir()] == ["run"]


# --- audio and transcripts (align_utterance, align_corpus) ---------------------------------------------

@pytest.fixture(scope="module")
def speech(tiny_run):
    """A real utterance: (audio path, its transcript text)."""
    folder = tiny_run / "demo/heldout/heldout01"
    return folder / "audio.wav", (folder / "transcript.txt").read_text().strip()


def bad_audio(kind, folder, good):
    path = folder / {"video only": "frames.mkv"}.get(kind, "speech.wav")
    if kind == "missing":
        return path
    if kind == "not audio":
        path.write_text("these are words, not sound\n")
    elif kind == "zero length":
        path.write_bytes(b"")
    elif kind == "silent":
        from talkmesh.io.audio import write_wav

        write_wav(path, np.zeros(16000), 16000)
    elif kind == "truncated":
        path.write_bytes(good.read_bytes()[: good.stat().st_size // 3])
    elif kind == "video only":
        result = run_ffmpeg(["-y", "-f", "lavfi", "-i", "testsrc=size=64x48:rate=10:duration=1", "-c:v", "ffv1", path])
        assert result.returncode == 0, result.stderr
    return path


@pytest.mark.parametrize("kind", ["missing", "not audio", "zero length", "silent", "truncated", "video only"])
def test_bad_audio_is_refused_with_its_name(speech, tmp_path, kind):
    from talkmesh.corpus.align import align

    path = bad_audio(kind, tmp_path, speech[0])
    with pytest.raises(InputError) as error:
        align(path, transcript=speech[1])
    assert_names(error, path)


@pytest.mark.parametrize("kind", ["not UTF-8", "empty", "only punctuation", "binary TextGrid", "TextGrid of text"])
def test_a_bad_transcript_is_refused_with_its_name(speech, tmp_path, kind):
    from talkmesh.corpus.align import align

    suffix = ".TextGrid" if "TextGrid" in kind else ".txt"
    path = tmp_path / f"transcript{suffix}"
    path.write_bytes({"not UTF-8": "caf\xe9 cr\xe8me br\xfbl\xe9e".encode("latin-1"), "empty": b"",
                      "only punctuation": b"... !!! ???\n", "binary TextGrid": bytes(range(256)),
                      "TextGrid of text": speech[1].encode()}[kind])
    with pytest.raises(InputError) as error:
        align(speech[0], **({"textgrid": path} if suffix == ".TextGrid" else {"transcript": path}))
    assert_names(error, path)


def test_non_audio_speech_fails_its_job_with_the_name_and_leaves_no_alignment(repo_root, tmp_path):
    audio = tmp_path / "not speech.wav"
    audio.write_text("not sound")
    run = tmp_path / "run"
    result = snakemake(repo_root, run, "results/speech/take1/alignment.TextGrid",
                       f"utterances={{take1: {{audio: '{audio}', transcript: 'hello world'}}}}")
    assert result.returncode != 0 and "not speech.wav" in result.stderr
    assert written_besides_logs(run) == []


def test_a_missing_input_file_is_named_by_snakemake_and_nothing_runs(repo_root, tmp_path):
    result = snakemake(repo_root, tmp_path, "results/speech/take1/alignment.TextGrid",
                       f"utterances={{take1: {{audio: '{tmp_path / 'nowhere.wav'}', transcript: 'hello'}}}}")
    assert result.returncode != 0 and "Missing input files" in result.stderr and "nowhere.wav" in result.stderr
    assert not (tmp_path / "results").exists()


def test_speech_and_transcript_at_paths_with_spaces_are_aligned(repo_root, speech, tmp_path):
    folder = tmp_path / "my takes" / "day one"
    folder.mkdir(parents=True)
    audio, transcript = folder / "take 1.wav", folder / "take 1.txt"
    shutil.copy(speech[0], audio)
    transcript.write_text(speech[1] + "\n")
    run = tmp_path / "run with spaces"
    result = snakemake(repo_root, run, "results/speech/take1/alignment.TextGrid",
                       f"utterances={{take1: {{audio: '{audio}', transcript: '{transcript}'}}}}")
    assert result.returncode == 0, result.stderr[-2000:]
    from talkmesh.io.textgrid import read_textgrid

    words = [word.label for word in read_textgrid(run / "results/speech/take1/alignment.TextGrid").words]
    assert words == [word.strip(".,;:!?\"'").lower() for word in speech[1].split()]


# --- videos (digitize, track_drive) ------------------------------------------------------------------

def bad_video(kind, folder, good):
    path = folder / "clip.mp4"
    if kind == "missing":
        return path
    if kind == "not video":
        path.write_text("this is text, not a video\n")
    elif kind == "zero length":
        path.write_bytes(b"")
    elif kind == "truncated":
        path.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    elif kind == "audio only":
        path = folder / "clip.wav"
        shutil.copy(good.parent / "audio.wav", path)
    else:
        size, frames = {"one frame": ("64x48", 1), "huge frames": ("7700x4400", 2)}[kind]
        path = folder / "clip.mkv"
        result = run_ffmpeg(["-y", "-f", "lavfi", "-i", f"color=c=gray:size={size}:rate=10", "-frames:v", frames,
                             "-c:v", "ffv1", path])
        assert result.returncode == 0, result.stderr
    return path


VIDEO_FAULTS = ["missing", "not video", "zero length", "truncated", "audio only", "one frame", "huge frames"]


@pytest.mark.parametrize("kind", VIDEO_FAULTS)
def test_a_bad_corpus_video_is_refused_with_its_name_and_nothing_is_written(tiny_run, tmp_path, kind):
    from talkmesh.corpus.digitize import digitize

    path = bad_video(kind, tmp_path, tiny_run / "demo/heldout/heldout01/video.mp4")
    out = tmp_path / "out"
    with pytest.raises(InputError) as error:
        digitize(path, out / "frames.mkv", out / "info.json", out / "audio.wav", (320, 240))
    assert_names(error, path)
    assert files_in(out) == [] if out.exists() else True


@pytest.mark.parametrize("kind", ["not video", "zero length", "huge frames"])
def test_a_bad_drive_video_is_refused_with_its_name_and_nothing_is_written(tiny_run, tmp_path, kind):
    from talkmesh.tracking.clips import track_video

    path = bad_video(kind, tmp_path, tiny_run / "demo/heldout/heldout01/video.mp4")
    out = tmp_path / "out"
    with pytest.raises(InputError) as error:
        track_video(path, out / "track.npz", points_path=tiny_run / "demo/points.json")
    assert_names(error, path)
    assert not out.exists() or files_in(out) == []


# --- tracking points --------------------------------------------------------------------------------

@pytest.mark.parametrize("kind", ["NaN", "47 points", "not JSON", "not UTF-8", "wrong shape"])
def test_bad_points_are_refused_with_their_name_and_nothing_is_written(tiny_run, tmp_path, kind):
    from talkmesh.tracking.clips import track_video

    points = json.loads((tiny_run / "demo/points.json").read_text())["points"]
    path = tmp_path / "points.json"
    if kind == "NaN":
        points[7][1] = math.nan
        path.write_text(json.dumps({"points": points}))
    elif kind == "47 points":
        path.write_text(json.dumps({"points": points[:47]}))
    elif kind == "wrong shape":
        path.write_text(json.dumps({"points": [[x, y, 0] for x, y in points]}))
    elif kind == "not JSON":
        path.write_text("points: 1 2 3")
    else:
        path.write_bytes(b'{"points": "\xff\xfe"}')
    out = tmp_path / "out"
    with pytest.raises(InputError) as error:
        track_video(tiny_run / "demo/heldout/heldout01/video.mp4", out / "track.npz", points_path=path)
    assert_names(error, path)
    assert not out.exists() or files_in(out) == []


# --- example meshes and feature vertices (meshik_prepare) ---------------------------------------------

def write_ascii_ply(path, vertices, faces):
    lines = ["ply", "format ascii 1.0", f"element vertex {len(vertices)}", "property float x", "property float y",
             "property float z", f"element face {len(faces)}", "property list uchar int vertex_indices", "end_header"]
    lines += [" ".join(repr(float(value)) for value in vertex) for vertex in vertices]
    lines += ["3 " + " ".join(str(int(index)) for index in face) for face in faces]
    Path(path).write_text("\n".join(lines) + "\n")


@pytest.fixture
def example_folder(tiny_run, tmp_path):
    """Three example meshes of the demo rig and its feature vertices, to damage."""
    folder = tmp_path / "examples"
    folder.mkdir()
    for name in ("neutral", "jawOpen", "mouthSmile_L"):
        shutil.copy(tiny_run / f"demo/rig/{name}.ply", folder / f"{name}.ply")
    shutil.copy(tiny_run / "demo/rig/feature_vertices.json", folder / "feature_vertices.json")
    return folder


MESH_FAULTS = ["NaN vertex", "infinite vertex in OBJ", "other connectivity", "fewer vertices", "face out of range",
               "not a mesh", "empty file", "no meshes", "47 feature vertices", "feature vertex out of range",
               "feature vertices not JSON"]


@pytest.mark.parametrize("kind", MESH_FAULTS)
def test_bad_example_meshes_are_refused_with_the_file_and_nothing_is_written(example_folder, tmp_path, kind):
    from talkmesh.io.ply import read_ply
    from talkmesh.meshik.animate import prepare_examples

    vertices, faces = read_ply(example_folder / "jawOpen.ply")
    features = example_folder / "feature_vertices.json"
    named = example_folder / "jawOpen.ply"
    if kind == "NaN vertex":
        vertices[10, 1] = math.nan
        write_ascii_ply(named, vertices, faces)
    elif kind == "infinite vertex in OBJ":
        named.unlink()
        named = example_folder / "jawOpen.obj"
        named.write_text("".join(f"v {x!r} {y!r} {z!r}\n" for x, y, z in vertices).replace("v 0.", "v inf", 1)
                         + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in faces))
    elif kind == "other connectivity":
        faces[[3, 4]] = faces[[4, 3]]
        faces[0] = faces[0][::-1]
        write_ascii_ply(named, vertices, faces)
    elif kind == "fewer vertices":
        keep = faces.max(axis=1) < len(vertices) - 1
        write_ascii_ply(named, vertices[:-1], faces[keep])
    elif kind == "face out of range":
        faces[5, 2] = len(vertices) + 10
        write_ascii_ply(named, vertices, faces)
    elif kind == "not a mesh":
        named.write_text("hello, I am not a mesh\n")
    elif kind == "empty file":
        named.write_bytes(b"")
    elif kind == "no meshes":
        for path in example_folder.glob("*.ply"):
            path.unlink()
        named = example_folder
    else:
        ids = json.loads(features.read_text())
        ids = ids["vertices"] if isinstance(ids, dict) else ids
        if kind == "47 feature vertices":
            ids = ids[:47]
        elif kind == "feature vertex out of range":
            ids[3] = len(vertices) + 5
        features.write_text("[1, 2," if kind == "feature vertices not JSON" else json.dumps(ids))
        named = features
    out = tmp_path / "prepared"
    with pytest.raises(InputError) as error:
        prepare_examples(example_folder, features, out / "examples.npz")
    assert_names(error, named)
    assert not out.exists() or files_in(out) == []


def test_an_example_with_nans_fails_meshik_prepare_and_leaves_no_examples_file(repo_root, example_folder, tmp_path):
    vertices, faces = __import__("talkmesh.io.ply", fromlist=["read_ply"]).read_ply(example_folder / "jawOpen.ply")
    vertices[0, 0] = math.nan
    write_ascii_ply(example_folder / "jawOpen.ply", vertices, faces)
    run = tmp_path / "run"
    result = snakemake(repo_root, run, "results/meshik/examples.npz",
                       f"meshes={{examples: '{example_folder}', feature_vertices: "
                       f"'{example_folder / 'feature_vertices.json'}'}}")
    assert result.returncode != 0 and "jawOpen.ply: mesh has NaN" in result.stderr
    assert not (run / "results/meshik/examples.npz").exists()
    assert written_besides_logs(run) == []


# --- fuzzing the file readers --------------------------------------------------------------------------

def mutations(base):
    """Damaged copies of ``base`` bytes: bytes replaced, a cut, a stretch zeroed, bytes inserted."""
    edits = st.lists(st.tuples(st.sampled_from(["set", "cut", "zero", "insert"]), st.floats(0, 1),
                               st.binary(min_size=1, max_size=12)), min_size=1, max_size=4)

    def apply(steps):
        data = bytearray(base)
        for kind, where, payload in steps:
            at = int(where * max(len(data) - 1, 0))
            if kind == "set":
                data[at:at + len(payload)] = payload
            elif kind == "cut":
                del data[at:]
            elif kind == "zero":
                data[at:at + 16] = bytes(len(data[at:at + 16]))
            else:
                data[at:at] = payload
        return bytes(data)

    return edits.map(apply)


def check_mesh(result):
    vertices, faces = result
    assert vertices.ndim == 2 and vertices.shape[1] == 3 and np.isfinite(vertices).all()
    assert faces.ndim == 2 and faces.shape[1] == 3
    assert faces.size == 0 or (faces.min() >= 0 and faces.max() < len(vertices))


TRIANGLES = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]])
CORNERS = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])


@pytest.fixture(scope="module")
def seed_files(tmp_path_factory):
    """Small valid files of every format the readers take, to mutate."""
    from talkmesh.io import exr
    from talkmesh.io.obj import write_obj
    from talkmesh.io.ply import write_ply
    from talkmesh.io.textgrid import Alignment, Segment, write_textgrid

    folder = tmp_path_factory.mktemp("seeds")
    write_ply(folder / "binary.ply", CORNERS, TRIANGLES)
    write_ascii_ply(folder / "ascii.ply", CORNERS, TRIANGLES)
    write_obj(folder / "mesh.obj", CORNERS, TRIANGLES)
    write_textgrid(folder / "long.TextGrid", Alignment(
        words=[Segment(0.1, 0.5, "hello")], phones=[Segment(0.1, 0.3, "HH"), Segment(0.3, 0.5, "AH")], duration_s=0.8))
    flow = np.random.default_rng(0).normal(size=(6, 8, 2)).astype(np.float32)
    exr.write_flow_chunk(folder / "chunk.exr", [flow, 2 * flow], 5)
    return {path.name: path.read_bytes() for path in folder.iterdir()}


def reads_or_refuses(read, data, tmp_path, name, check=None):
    path = tmp_path / name
    path.write_bytes(data)
    try:
        result = read(path)
    except InputError as error:
        assert str(path) in str(error)
        return
    if check is not None:
        check(result)


@FUZZ
@given(data=st.data())
def test_fuzzed_ply_files_are_read_or_refused_with_input_error(seed_files, tmp_path, data):
    from talkmesh.io.ply import read_ply

    base = seed_files[data.draw(st.sampled_from(["binary.ply", "ascii.ply"]))]
    reads_or_refuses(read_ply, data.draw(mutations(base)), tmp_path, "fuzz.ply", check_mesh)


@pytest.mark.parametrize("line", [b"property", b"format", b"property list uchar"])
def test_a_ply_header_line_cut_short_is_refused_with_input_error(tmp_path, line):
    """Found by the fuzz test above: a header keyword with nothing after it was an IndexError."""
    from talkmesh.io.ply import read_ply

    path = tmp_path / "short.ply"
    path.write_bytes(b"ply\nformat ascii 1.0\nelement vertex 1\n" + line + b"\nend_header\n0 0 0\n")
    with pytest.raises(InputError, match="short.ply.*re-export the mesh"):
        read_ply(path)


OBJ_LINES = st.one_of(
    st.builds(lambda values: "v " + " ".join(values),
              st.lists(st.sampled_from(["0", "1.5", "-2e3", "nan", "inf", "1e400", "x", ""]), min_size=0, max_size=5)),
    st.builds(lambda values: "f " + " ".join(values),
              st.lists(st.sampled_from(["1", "2", "3", "4", "-1", "0", "5", "99", "1/2", "2//3", "a", "3/x/1"]),
                       min_size=0, max_size=6)),
    st.sampled_from(["# comment", "vt 0 1", "vn 0 0 1", "g group", "usemtl skin", "s off", "", "   ", "mtllib a.mtl"]),
    st.text(max_size=20),
)


@FUZZ
@given(lines=st.lists(OBJ_LINES, max_size=30))
def test_fuzzed_obj_files_are_read_or_refused_with_input_error(tmp_path, lines):
    from talkmesh.io.obj import read_obj

    reads_or_refuses(read_obj, "\n".join(lines).encode("utf-8", "surrogatepass"), tmp_path, "fuzz.obj", check_mesh)


@FUZZ
@given(data=st.data())
def test_fuzzed_obj_bytes_are_read_or_refused_with_input_error(seed_files, tmp_path, data):
    from talkmesh.io.obj import read_obj

    reads_or_refuses(read_obj, data.draw(mutations(seed_files["mesh.obj"])), tmp_path, "fuzz.obj", check_mesh)


def check_alignment(alignment):
    for tier in (alignment.words, alignment.phones):
        for segment in tier:
            assert math.isfinite(segment.start_s) and segment.start_s <= segment.end_s <= alignment.duration_s + 1e-6


@FUZZ
@given(data=st.data())
def test_fuzzed_textgrids_are_read_or_refused_with_input_error(seed_files, tmp_path, data):
    from talkmesh.io.textgrid import read_textgrid

    text = seed_files["long.TextGrid"].decode()
    # mutate the text's values as well as its bytes: numbers, labels and counts are where readers go wrong
    tokens = data.draw(st.lists(st.tuples(st.sampled_from(["0.1", "0.5", "0.8", "size = 2", '"hello"', '"phones"']),
                                          st.sampled_from(["-1", "1e308", "nan", "2", "0", '""', '"x"', "", "99999"])),
                                max_size=3))
    for old, new in tokens:
        text = text.replace(old, new, 1)
    reads_or_refuses(read_textgrid, data.draw(mutations(text.encode())), tmp_path, "fuzz.TextGrid", check_alignment)


def check_flows(result):
    frames, flows = result
    assert flows.ndim == 4 and flows.shape[-1] == 2 and len(frames) == len(flows)


@FUZZ
@given(data=st.data())
def test_fuzzed_exr_flow_chunks_are_read_or_refused_with_input_error(seed_files, tmp_path, data):
    from talkmesh.io.exr import read_flow_chunk

    reads_or_refuses(read_flow_chunk, data.draw(mutations(seed_files["chunk.exr"])), tmp_path, "fuzz.exr",
                     check_flows)
