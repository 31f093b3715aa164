"""Configuration checks, paths and small input functions shared by the stages."""

import glob
from pathlib import Path

from talkmesh.core.settings import meshik_settings, validate_config
from talkmesh.corpus.takes import (TRANSCRIPT_SUFFIXES, has_known_timing, resolve_takes, take_settings,
                                  transcript_files)
from talkmesh.stages.code import library_digest

validate_config(config, Path(workflow.basedir) / "workflow" / "schemas" / "config.schema.yaml")


def library_code(script):
    """The digest of the talkmesh code that ``workflow/scripts/<script>`` runs (its modules and theirs, read with
    ``ast``: talkmesh.stages.code), a ``params:`` entry of its rules: an edit of a library module reruns exactly
    the rules that run it, and what follows."""
    return library_digest(Path(workflow.basedir) / "workflow" / "scripts" / script, Path(workflow.basedir) / "talkmesh")


onstart:
    # before any job: a read-only or unwritable working folder is one clear message, not a failed job
    from talkmesh.io.atomic import check_writable

    check_writable("results")

DEMO = "results/demo"
HELD_OUT = [f"heldout{number:02d}" for number in range(1, config["demo"]["held_out"] + 1)]
FILM_CHUNKS = {"corpus": config["demo"]["film_chunks"], **{name: 1 for name in HELD_OUT}}


wildcard_constraints:
    kind="drive|speech",
    recording="corpus|heldout[0-9]+",
    held_out="heldout[0-9]+",
    chunk="[0-9]+",


def demo_truth(wildcards):
    """The truth of a demo recording: the corpus or one held-out sentence."""
    if wildcards.recording == "corpus":
        return f"{DEMO}/truth/corpus.npz"
    return f"{DEMO}/truth/heldout/{wildcards.recording}.npz"


def demo_film_chunks(recording):
    """The rendered chunks of one demo recording, in order; ``recording`` may be a wildcard pattern."""
    if recording == "corpus":
        return [f"{DEMO}/film/corpus/{chunk:03d}.mp4" for chunk in range(FILM_CHUNKS["corpus"])]
    return [f"{DEMO}/film/{recording}/000.mp4"]


def film_chunk_count(wildcards):
    """How many chunks a recording is rendered in."""
    return FILM_CHUNKS[wildcards.recording]


# --- the corpus and the utterances -------------------------------------------------------------------

USING_DEMO = config["corpus"]["video"] is None
# one video, or many takes (a folder, glob or list), each with its transcript (talkmesh.corpus.takes)
CORPUS_TAKES = resolve_takes(f"{DEMO}/corpus.mp4", f"{DEMO}/corpus.txt") if USING_DEMO else resolve_takes(
    config["corpus"]["video"], config["corpus"]["transcript"])
CORPUS_VIDEO = CORPUS_TAKES[0].video  # the reference take: its first frame is the corpus's reference frame
CORPUS_KNOWN_TIMING = any((take.transcript or "").endswith(".align") for take in CORPUS_TAKES)
SPEAKER_ALIGNER = "results/corpus/speaker_aligner.npz"
if config["align"]["corpus_speaker"] and not any(has_known_timing(take) for take in CORPUS_TAKES):
    from talkmesh.core.errors import InputError

    raise InputError("config key align.corpus_speaker", "needs corpus takes with a known word timing (.align or "
                     ".TextGrid transcripts) to learn the speaker's voice from, and this corpus has none",
                     "give the takes their word timing, or set align.corpus_speaker to false")


def speaker_aligner(wildcards=None):
    """The corpus speaker's phone models when the utterances are his (align.corpus_speaker), else nothing."""
    return [SPEAKER_ALIGNER] if config["align"]["corpus_speaker"] else []


def corpus_videos(wildcards=None):
    return [take.video for take in CORPUS_TAKES]


def corpus_transcripts(wildcards=None):
    return transcript_files(CORPUS_TAKES)


def corpus_metric_files(wildcards=None):
    """A real corpus's measures, where there is no truth: the rigid points' jitter, the alignment against the
    clips' own word timing when their transcripts are .align files, and the test sentences (utterances with a drive
    video of the same name) against the speaker's own video."""
    if USING_DEMO:
        return []
    return (["results/metrics/stabilize.json"] + (["results/metrics/align.json"] if CORPUS_KNOWN_TIMING else [])
            + (["results/metrics/real_speaker.json"] if REAL_TEST_SENTENCES else []))
SPEECH_FPS = 30000 / 1001
SPEECH_FROM = config["meshik"]["speech_from"]  # where speech meshes come from: corpus_animation or face_video


def demo_utterances():
    return {name: {"audio": f"{DEMO}/heldout/{name}/audio.wav", "transcript": f"{DEMO}/heldout/{name}/transcript.txt"}
            for name in HELD_OUT}


UTTERANCES = config["utterances"] or (demo_utterances() if USING_DEMO else {})


def utterance_audio(wildcards):
    return UTTERANCES[getattr(wildcards, "utt", None) or wildcards.name]["audio"]


def utterance_transcript_file(wildcards):
    """The transcript as a file input when it names one (.txt, .TextGrid or .align; the demo's do), else nothing."""
    transcript = UTTERANCES[wildcards.utt].get("transcript")
    return [transcript] if transcript and Path(transcript).suffix in TRANSCRIPT_SUFFIXES else []


def utterance_transcript_text(wildcards):
    """An inline transcript given in the config, or None."""
    transcript = UTTERANCES[wildcards.utt].get("transcript")
    return None if not transcript or Path(transcript).suffix in TRANSCRIPT_SUFFIXES else transcript


def utterance_known_timing(wildcards):
    """The utterance's own word timing when its transcript is a .align file (to measure the alignment), else nothing."""
    transcript = UTTERANCES[wildcards.utt].get("transcript")
    return [transcript] if transcript and Path(transcript).suffix == ".align" else []


def flow_chunk_files(wildcards=None):
    return [f"results/corpus/flow/{chunk:03d}.exr" for chunk in range(config["flow"]["chunks"])]


def analysis_chunk_files(wildcards=None):
    return [f"results/mmm/analysis/{chunk:03d}.npz" for chunk in range(config["mmm"]["analysis_chunks"])]


def final_targets(wildcards=None):
    """What `snakemake` with no target builds: the demo when it is used, the corpus stages, the metrics
    wherever there is ground truth, and the alignment of every utterance."""
    targets = flow_chunk_files() + ["results/corpus/alignment.TextGrid"]
    targets += [f"results/speech/{name}/alignment.TextGrid" for name in UTTERANCES]
    targets += [f"results/drive/{name}/meshes" for name in DRIVE]
    targets += [f"results/speech/{name}/meshes" for name in UTTERANCES] + export_targets()
    targets += report_targets() + corpus_metric_files()
    if USING_DEMO:
        targets += rules.demo.input + ["results/metrics/align.json", "results/metrics/track.json",
                                       "results/metrics/mmm.json", "results/metrics/speech.json",
                                       "results/metrics/speech_video.json"]
    return targets


# --- meshes and drive videos ------------------------------------------------------------------------

EXAMPLES = config["meshes"]["examples"] or f"{DEMO}/rig"


def example_inputs(wildcards=None):
    """The example meshes (a folder, glob or file list) and, when configured, the feature-vertex file;
    the demo rig's folder holds its own feature_vertices.json. A glob is expanded here, so that its files are the
    rule's inputs (one that matches nothing stays as given, and the run stops naming it)."""
    examples = EXAMPLES
    if isinstance(examples, str) and any(character in examples for character in "*?["):
        examples = sorted(glob.glob(examples)) or examples
    inputs = {"examples": examples}
    if config["meshes"]["feature_vertices"]:
        inputs["feature_vertices"] = config["meshes"]["feature_vertices"]
    return inputs


# the user's clicks; else the demo's; else found on a real corpus's first frame by the face detector (corpus_points)
CORPUS_POINTS = config["tracking"]["points"] or (f"{DEMO}/points.json" if USING_DEMO else "results/corpus/points.json")


def demo_drive():
    """With the demo, its held-out sentences' true renders are driven too: tracking and MeshIK measured alone."""
    return {name: {"video": f"{DEMO}/heldout/{name}/video.mp4", "points": None} for name in HELD_OUT}


DRIVE = config["drive"] or (demo_drive() if USING_DEMO else {})


def drive_video(wildcards):
    return DRIVE[wildcards.name]["video"]


def drive_points(wildcards):
    """The drive video's own first-frame points, or the corpus reference frame and its points to carry over."""
    points = DRIVE[wildcards.name].get("points")
    if points:
        return {"points": points}
    return {"reference_points": CORPUS_POINTS, "reference_video": CORPUS_VIDEO}


def drive_corrections(wildcards):
    """Keyframe corrections of one drive video: {frame: points}."""
    return config["tracking"]["corrections"].get(wildcards.name, {})


# --- exports -----------------------------------------------------------------------------------------

def export_inputs(wildcards):
    """The meshes an export carries, with the speech audio or the drive track (which holds the video's rate)."""
    inputs = {"meshes": f"results/{wildcards.kind}/{wildcards.name}/meshes"}
    if wildcards.kind == "speech":
        inputs["audio"] = UTTERANCES[wildcards.name]["audio"]
    else:
        inputs["track"] = f"results/drive/{wildcards.name}/track.npz"
    return inputs


def glb_inputs(wildcards):
    """What the glTF's weights come from: an utterance's example weights when its meshes are their blend (speech
    from the corpus animation: no fit), else the meshes, fitted; with the speech audio or the drive track."""
    inputs = export_inputs(wildcards)
    if wildcards.kind == "speech" and SPEECH_FROM == "corpus_animation":
        inputs.pop("meshes")
        inputs["example_weights"] = f"results/speech/{wildcards.name}/weights.npz"
    return inputs


def export_fps(wildcards):
    """Speech meshes run at 29.97 fps; a drive video's at its own rate, read from its track (None here)."""
    return SPEECH_FPS if wildcards.kind == "speech" else None


def export_targets():
    """The deliverables config["export"] turns on, for every utterance and drive video."""
    on = config["export"]
    files = [file for key, file in (("usd", "animation.usdc"), ("glb", "animation.glb"), ("arkit_csv", "arkit.csv"),
                                    ("arkit_csv", "livelinkface.csv"), ("preview", "preview.mp4"),
                                    ("blend", "animation.blend"), ("fbx", "animation.fbx")) if on[key]]
    targets = []
    for kind, names in (("speech", UTTERANCES), ("drive", DRIVE)):
        for name in names:
            targets += [f"results/{kind}/{name}/{file}" for file in files]
    if on["timeline"]:
        targets += [f"results/speech/{name}/timeline.tsv" for name in UTTERANCES]
    return targets


def blender_inputs(wildcards):
    """What Blender builds a .blend or FBX from: the .glb, and the speech audio or the drive track (its rate)."""
    inputs = export_inputs(wildcards)
    inputs.pop("meshes")
    return {**inputs, "glb": f"results/{wildcards.kind}/{wildcards.name}/animation.glb"}


def preview_inputs(wildcards):
    """The face video the points were tracked in, the track, the meshes, and the speech audio."""
    inputs = {"track": f"results/{wildcards.kind}/{wildcards.name}/track.npz",
              "meshes": f"results/{wildcards.kind}/{wildcards.name}/meshes"}
    if wildcards.kind == "speech":
        return {**inputs, "video": f"results/speech/{wildcards.name}/face.mp4",
                "audio": UTTERANCES[wildcards.name]["audio"]}
    return {**inputs, "video": DRIVE[wildcards.name]["video"]}


# --- the report ------------------------------------------------------------------------------------

def metric_files(wildcards=None):
    """Every measure the run writes: the stages against the demo truth, each clip's, and each blendshape fit."""
    files = []
    if USING_DEMO:
        files += [f"results/metrics/{stage}.json" for stage in
                  ("align", "stabilize", "flow", "mmm", "track", "meshik", "speech", "speech_video")]
        if SPEECH_FROM == "corpus_animation":
            files += ["results/metrics/speech_trajectory.json"]
        files += [f"results/{kind}/{name}/metrics.json" for kind in ("speech", "drive") for name in HELD_OUT]
    if config["export"]["glb"]:
        files += [f"results/{kind}/{name}/blendshape_fit.json" for kind, names in (("speech", UTTERANCES),
                                                                                 ("drive", DRIVE)) for name in names]
    return files


def report_inputs_before_benchmarks(wildcards=None):
    """The figures, tables and deliverables the speed figure waits for, so it sees every job's benchmark."""
    figures = [target for target in report_targets() if target != "results/report/benchmarks.png"]
    return figures + export_targets() + metric_files()


def report_targets():
    """The report's figures and tables (`snakemake --report results/report.html` collects them)."""
    targets = ["results/report/benchmarks.png"]
    if UTTERANCES:
        targets += ["results/report/mmm/prototypes.png"]
        targets += [f"results/report/speech/{name}/alignment.png" for name in UTTERANCES]
    targets += [f"results/report/{kind}/{name}/tracking.png" for kind, names in (("speech", UTTERANCES),
                                                                               ("drive", DRIVE)) for name in names]
    if metric_files():
        targets += ["results/report/metrics.html"]
    return targets


if config["export"]["blend"] or config["export"]["fbx"]:
    from talkmesh.export.blender import INSTALL_HINT, find_blender_python
    from talkmesh.core.errors import InputError

    if find_blender_python(config["export"]["blender_python"]) is None:
        raise InputError("config keys export.blend / export.fbx", "need Blender's Python (bpy), which was not found",
                         INSTALL_HINT)
