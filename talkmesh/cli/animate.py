"""One more line of dialogue from a finished run's model: align, synthesize the weights, write the deliverables.

A *model* is a finished run's ``results/`` folder (``meshik.speech_from: corpus_animation``, the default); of it
``talkmesh animate`` reads four files (:data:`MODEL_FILES`):

- ``meshik/examples.npz``: the example meshes (rule ``meshik_prepare``);
- ``meshik/speech_model.npz``: the speech model of the corpus animation's example weights (``speech_train``):
  phoneme trajectories, or a phone window, which may read the line's audio too (``mmm.trajectory.audio_window_s``);
- ``corpus/weights.npz`` and ``corpus/frame_phones.tsv``: the corpus animation's example weights and the corpus's
  frame phones, from which the eyes and brows (blinks) are taken, as the ``speech_meshes`` rule takes them.

The utterance is aligned as the ``align_utterance`` rule aligns it (its only setting, the 29.97 fps frame rate of
speech, is :data:`SPEECH_FPS`), and every number comes from the functions the workflow's rules call
(:func:`talkmesh.corpus.align.align`, :func:`talkmesh.meshik.speech.speech_weights`,
:func:`talkmesh.export.blendshapes.export_glb_weights`, :func:`talkmesh.export.arkit.write_arkit_csv`, ...), so the
files are the workflow's for the same utterance. A :class:`Model` is loaded once (:func:`load_model`) and animates
any number of utterances (:func:`animate_utterance`); the pocketsphinx models are loaded once per process too.

Outputs go to a hidden folder beside the output folder and are moved into it only when all are written, so a
failed line leaves nothing in it.
"""
import contextlib
import dataclasses
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from talkmesh.core.errors import InputError

SPEECH_FPS = 30000 / 1001
"""Frame rate of speech animation (the workflow's ``SPEECH_FPS``, ``align_utterance``'s ``fps``)."""

MODEL_FILES = {"examples": "meshik/examples.npz", "speech_model": "meshik/speech_model.npz",
               "corpus_weights": "corpus/weights.npz", "corpus_labels": "corpus/frame_phones.tsv"}
"""The files of a finished run's ``results/`` folder the command reads, by role."""

FORMATS = ("glb", "usd", "arkit", "livelink", "timeline", "ply")
"""What ``--format`` may name; each writes the workflow's file of the same content (:data:`OUTPUT_FILES`)."""

DEFAULT_FORMATS = ("glb", "arkit")

OUTPUT_FILES = {"glb": ["animation.glb"], "usd": ["animation.usdc"], "arkit": ["arkit.csv"],
                "livelink": ["livelinkface.csv"], "timeline": ["timeline.tsv", "timeline.json"], "ply": ["meshes"]}
"""Files each format writes in the output folder (``alignment.TextGrid`` is always written too)."""

_BUILD_HINT = ("point at the results/ folder of a finished run made with this talkmesh (meshik.speech_from: "
               "corpus_animation, the default), or make it in that run's folder: snakemake --cores 2 "
               "results/meshik/speech_model.npz")


@dataclasses.dataclass
class Model:
    """A speaker's model, loaded once.

    Attributes
    ----------
    folder : Path
        The results/ folder it came from.
    prepared : dict
        The example set: ``names (k,)``, ``vertices (k, n, 3)``, ``faces (m, 3)``, ``reference``, ``handles (48,)``.
    speech_model : talkmesh.mmm.phone_window.PhoneWindowModel or talkmesh.mmm.trajectory.PhonemeModels
    corpus_weights : (Tc, k) float64
    corpus_labels : (Tc,) str
    basis : talkmesh.export.blendshapes.BlendshapeBasis
        The glTF's morph targets: the examples other than the reference.
    """

    folder: Path
    prepared: dict
    speech_model: object
    corpus_weights: np.ndarray
    corpus_labels: np.ndarray
    basis: object


def load_model(folder):
    """Read and check a finished run's model (:data:`MODEL_FILES` in ``folder``, a run's ``results/`` folder, or in
    ``folder/results``).

    Raises
    ------
    InputError
        Naming the file, when the folder or a file is missing, damaged, or of another version or example set.
    """
    from talkmesh.export.blendshapes import blendshape_basis
    from talkmesh.io.records import read_npz
    from talkmesh.io.textgrid import read_frame_labels
    from talkmesh.meshik.speech import read_speech_model

    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(folder, "is not a folder", "give a finished run's results/ folder as MODEL")
    if not (folder / MODEL_FILES["examples"]).exists() and (folder / "results" / MODEL_FILES["examples"]).exists():
        folder = folder / "results"  # the run's folder, holding results/
    paths = {role: folder / name for role, name in MODEL_FILES.items()}
    missing = [path for path in paths.values() if not path.is_file()]
    if missing:
        raise InputError(missing[0], "is missing: the model folder is incomplete (it needs "
                                     + ", ".join(MODEL_FILES.values()) + ")", _BUILD_HINT)
    with _model_file(paths["examples"]):
        prepared = read_npz(paths["examples"], keys=("names", "vertices", "faces", "reference", "handles"))
        basis = blendshape_basis(prepared["names"], prepared["vertices"], prepared["faces"], prepared["reference"])
    with _model_file(paths["speech_model"]):
        speech_model = read_speech_model(read_npz(paths["speech_model"]), paths["speech_model"])
    with _model_file(paths["corpus_weights"]):
        corpus_weights = read_npz(paths["corpus_weights"], keys=("weights",))["weights"].astype(np.float64)
    with _model_file(paths["corpus_labels"]):
        try:
            corpus_labels = read_frame_labels(paths["corpus_labels"])
        except (StopIteration, IndexError, UnicodeDecodeError) as error:
            raise InputError(paths["corpus_labels"], f"is not a frame-phone table ({type(error).__name__})") from None
    example_count = len(prepared["vertices"])
    if speech_model.dimensions != example_count:
        raise InputError(paths["speech_model"], f"models {speech_model.dimensions} example weights, "
                                                f"{paths['examples']} has {example_count} examples", _BUILD_HINT)
    if corpus_weights.ndim != 2 or corpus_weights.shape != (len(corpus_labels), example_count):
        raise InputError(paths["corpus_weights"], f"holds weights of shape {corpus_weights.shape}, not one row per "
                                                  f"corpus frame ({len(corpus_labels)}) of {example_count} examples",
                         _BUILD_HINT)
    return Model(folder=folder, prepared=prepared, speech_model=speech_model, corpus_weights=corpus_weights,
                 corpus_labels=corpus_labels, basis=basis)


@contextlib.contextmanager
def _model_file(path):
    """Any problem reading a model file is an InputError naming it, with the command's fix."""
    try:
        yield
    except InputError as error:
        raise InputError(path, error.problem if error.where == str(path) else str(error), _BUILD_HINT) from None
    except (KeyError, ValueError, OSError) as error:
        raise InputError(path, f"is not the file this version of talkmesh writes ({error})", _BUILD_HINT) from None


def parse_formats(text):
    """``"glb,arkit"`` as a tuple of known formats, in the order given; InputError names an unknown one."""
    formats = tuple(dict.fromkeys(part.strip().lower() for part in str(text).split(",") if part.strip()))
    unknown = [name for name in formats if name not in FORMATS]
    if unknown or not formats:
        raise InputError("--format", f"{', '.join(unknown) or 'nothing'} is not a format",
                         f"name one or more of {', '.join(FORMATS)}, separated by commas")
    return formats


def transcript_argument(value):
    """A transcript as :func:`talkmesh.corpus.align.align` takes it: a ``Path`` when ``value`` names an existing file,
    else the text itself; None stays None (recognition)."""
    if value is None:
        return None
    if isinstance(value, Path):
        return value
    text = str(value)
    if "\n" not in text and len(text) < 4096 and os.path.isfile(text):
        return Path(text)
    return text


def animate_utterance(model, audio_path, out_folder, transcript=None, formats=DEFAULT_FORMATS, corpus_speaker=False):
    """Animate one utterance with a loaded model and write the chosen deliverables to ``out_folder``.

    Parameters
    ----------
    model : Model
        From :func:`load_model`.
    audio_path : str or Path
        Speech in any format ffmpeg reads.
    out_folder : str or Path
        Where the files go (made if missing; files of the same names are replaced, each only once all are
        written).
    transcript : str, Path or None
        The words (text, a text file as a ``Path``, or a Praat TextGrid as a ``Path`` ending ``.TextGrid``); None
        recognizes them first.
    formats : sequence of str
        Of :data:`FORMATS`.
    corpus_speaker : bool
        The corpus's speaker says the line: its pocketsphinx alignment is realigned with his phone models
        (``corpus/speaker_aligner.npz``, which a run makes with ``align.corpus_speaker: true``), as
        ``align_utterance`` does then.

    Returns
    -------
    dict
        ``files`` (the paths written), ``frame_count``, ``fps``, ``duration_s``, ``words`` and ``seconds`` (wall
        time per step: ``align``, ``weights``, ``meshes``, then one per format, and ``total``).

    Raises
    ------
    InputError
        Unreadable, silent or empty audio, an empty transcript, speech that cannot be aligned; nothing is then
        written to ``out_folder``.
    """
    from talkmesh.corpus.align import align
    from talkmesh.corpus.speaker_align import realign_recording
    from talkmesh.io.textgrid import frame_labels, utterance_frame_count, write_textgrid
    from talkmesh.meshik.speech import blend_meshes, speech_weights, write_blended_meshes

    formats = parse_formats(",".join(formats))
    audio_path, out_folder = Path(audio_path), Path(out_folder)
    transcript = transcript_argument(transcript)
    seconds, started = {}, time.perf_counter()
    clock = [started]

    def lap(step):
        now = time.perf_counter()
        seconds[step] = now - clock[0]
        clock[0] = now

    textgrid = transcript if isinstance(transcript, Path) and transcript.suffix == ".TextGrid" else None
    alignment = align(audio_path, transcript=None if textgrid else transcript, textgrid=textgrid)
    if corpus_speaker and textgrid is None:
        alignment = realign_recording(_speaker_aligner(model), audio_path, alignment)
    frame_count = utterance_frame_count(alignment.duration_s, SPEECH_FPS)
    labels = frame_labels(alignment, SPEECH_FPS, frame_count)
    lap("align")
    weights = speech_weights(model.prepared, model.speech_model, labels, model.corpus_weights, model.corpus_labels,
                             where=model.folder / MODEL_FILES["speech_model"], fps=SPEECH_FPS, audio_path=audio_path)
    lap("weights")
    with _staging_folder(out_folder) as staging:
        write_textgrid(staging / "alignment.TextGrid", alignment)
        meshes = None
        if "ply" in formats:
            meshes = write_blended_meshes(model.prepared, weights, staging / "meshes")
        elif "usd" in formats:
            meshes = blend_meshes(model.prepared, weights)
        lap("meshes")
        for name in formats:
            _write_format(name, model, weights, meshes, staging, audio_path, alignment)
            lap(name)
    seconds["total"] = time.perf_counter() - started
    files = [out_folder / "alignment.TextGrid"] + [out_folder / file for name in formats for file in OUTPUT_FILES[name]]
    return {"files": files, "frame_count": frame_count, "fps": SPEECH_FPS, "duration_s": alignment.duration_s,
            "words": [word.label for word in alignment.words], "seconds": seconds}


def _speaker_aligner(model):
    """The run's phone models of its corpus speaker; InputError with the fix when the run made none."""
    from talkmesh.core.errors import InputError

    path = model.folder / "corpus" / "speaker_aligner.npz"
    if not path.is_file():
        raise InputError(path, "does not exist: this run learnt no phone models of its corpus's speaker",
                         "leave out --corpus-speaker, or rerun the workflow with align.corpus_speaker: true (its "
                         "corpus takes need their word timing)")
    return path


def _write_format(name, model, weights, meshes, folder, audio_path, alignment):
    from talkmesh.export.arkit import write_arkit_csv, write_live_link_csv
    from talkmesh.export.blendshapes import example_weights_as_blendshapes, export_glb_weights
    from talkmesh.export.timeline import write_timeline

    basis = model.basis
    if name == "glb":
        export_glb_weights(folder / "animation.glb", basis, weights, SPEECH_FPS)
    elif name in ("arkit", "livelink"):
        writer = write_arkit_csv if name == "arkit" else write_live_link_csv
        writer(folder / OUTPUT_FILES[name][0], example_weights_as_blendshapes(weights, basis.reference),
               basis.names, SPEECH_FPS, where=model.folder / MODEL_FILES["examples"])
    elif name == "usd":
        from talkmesh.io.usd import write_usd

        write_usd(folder / "animation.usdc", meshes, model.prepared["faces"], SPEECH_FPS,
                  audio_path=audio_path.absolute())
    elif name == "timeline":
        write_timeline(folder / "timeline.tsv", folder / "timeline.json", alignment)


@contextlib.contextmanager
def _staging_folder(out_folder):
    """A hidden folder beside ``out_folder`` to write into; on success its files replace those in ``out_folder``.

    The staging folder sits in the same parent, so relative paths from it (USD's reference to the audio) hold in
    the output folder too, and every move is a rename on one file system.
    """
    out_folder = Path(out_folder)
    from talkmesh.io.atomic import check_writable

    check_writable(out_folder.parent)
    staging = Path(tempfile.mkdtemp(prefix=f".{out_folder.name}.partial-", dir=out_folder.parent))
    try:
        yield staging
        out_folder.mkdir(exist_ok=True)
        for item in sorted(staging.iterdir()):
            target = out_folder / item.name
            if item.is_dir() and target.is_dir():
                shutil.rmtree(target)
            os.replace(item, target)
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def read_batch(path):
    """The lines of a batch file: ``audio<TAB>transcript`` per line (the transcript may be empty: recognition;
    ``#`` starts a comment line). Relative audio and transcript-file paths are relative to the batch file.

    Returns
    -------
    list of (int, Path, str or Path or None)
        Line number, audio, transcript.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as error:
        raise InputError(path, f"cannot be read as UTF-8 text ({error})",
                         "give a UTF-8 file of lines: audio<TAB>transcript") from None
    lines = []
    for number, line in enumerate(text.splitlines(), start=1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        audio, _, transcript = line.partition("\t")
        audio = Path(audio.strip())
        audio = audio if audio.is_absolute() else path.parent / audio
        transcript = transcript.strip() or None
        if transcript is not None and not os.path.isabs(transcript) and (path.parent / transcript).is_file():
            transcript = path.parent / transcript
        lines.append((number, audio, transcript_argument(transcript)))
    if not lines:
        raise InputError(path, "lists no utterance", "write one line per utterance: audio<TAB>transcript")
    return lines


def batch_out_folders(lines, out_folder):
    """One output folder per batch line: ``out_folder/<audio name>``, numbered by line where two share a name."""
    stems = [audio.stem for _, audio, _ in lines]
    return [Path(out_folder) / (stem if stems.count(stem) == 1 else f"{stem}-{number}")
            for (number, _, _), stem in zip(lines, stems)]
