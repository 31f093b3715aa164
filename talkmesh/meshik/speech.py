"""An utterance's meshes straight from the corpus animation (``meshik.speech_from: corpus_animation``).

Its example weights come from its frame phones by the speech model trained on the corpus video's own animation
(:func:`synthesize_weights`; ``meshik.speech_model``: the phone-window regression, or the phoneme trajectories); the eyes and brows, which the phones say nothing about, take the weights
of the corpus frames behind the face video (:func:`with_background_upper_face`); the meshes are the examples
blended by those weights, all frames in one array operation (:func:`blend_meshes`), and written only when PLY
files are wanted (:func:`write_blended_meshes`). Since the weights are known, the glTF morph weights and ARKit
curves are these weights themselves (:func:`talkmesh.export.blendshapes.export_glb_weights`), not a fit.

Everything here works in memory and imports nothing heavy (no video, no solver), so that ``talkmesh animate`` starts
quickly; the workflow's ``speech_meshes`` rule calls the same functions.
"""
from pathlib import Path

import numpy as np

from talkmesh.core.errors import InputError
from talkmesh.core.features import EYES_AND_BROWS, LIPS_JAW_AND_CHIN
from talkmesh.core.progress import Progress
from talkmesh.io.ply import write_ply
from talkmesh.mmm import audio_features, closures, phone_window
from talkmesh.mmm.phones import background_frames


def upper_face_examples(prepared, ratio=0.25):
    """The examples that move the eyes and brows and not what speech moves (blinks, brow raises, squints).

    An example counts when its largest feature-vertex offset on the lips, cheeks, jaw and chin is below
    ``ratio`` times its largest on the eyes and brows.

    Parameters
    ----------
    prepared : dict
        From :func:`talkmesh.meshik.animate.load_prepared`: ``vertices (k, n, 3)``, ``handles (48,)``,
        ``reference``.

    Returns
    -------
    (k,) bool
    """
    vertices, handles, reference = prepared["vertices"], prepared["handles"], int(prepared["reference"])
    offsets = np.linalg.norm(vertices[:, handles] - vertices[reference, handles], axis=-1)  # (k, 48)
    upper = offsets[:, list(EYES_AND_BROWS)].max(axis=1)
    lower = offsets[:, list(LIPS_JAW_AND_CHIN)].max(axis=1)
    return (upper > 0) & (lower < ratio * upper)


def read_speech_model(arrays, where):
    """The corpus animation's speech model from its arrays (``speech_model.npz``).

    Parameters
    ----------
    arrays : mapping of str to array
    where : str or Path
        Their file, for messages.

    Returns
    -------
    talkmesh.mmm.phone_window.PhoneWindowModel, talkmesh.mmm.dominance.DominanceModel,
    talkmesh.mmm.phone_window.CorrectedDominance, talkmesh.mmm.trajectory.PhonemeModels or
    talkmesh.mmm.closures.HoldingClosures
        A regression trained with the corpus's closed lips holds them at every /p b m/.
    """
    return closures.with_held_closures(phone_window.read_speech_model(arrays, where), arrays)


def synthesize_weights(model, labels, example_count, where="the speech model", fps=None, audio_path=None):
    """An utterance's example weights from its frame phones, by the corpus animation's speech model.

    Parameters
    ----------
    model : talkmesh.mmm.phone_window.PhoneWindowModel or talkmesh.mmm.trajectory.PhonemeModels
        From :func:`read_speech_model`.
    labels : (T,) str
        The utterance's phone at every video frame (:func:`talkmesh.io.textgrid.frame_labels`).
    example_count : int
        The number of example meshes, reference included.
    where : str or Path
        The model's file, for messages.
    fps : float, optional
        The frames' rate (default the corpus's; the phoneme trajectories count frames and ignore it).
    audio_path : str or Path, optional
        The utterance's audio, which a phone window trained with ``mmm.trajectory.audio_window_s`` reads.

    Returns
    -------
    (T, example_count) float64

    Raises
    ------
    InputError
        When the utterance gives no frame, or the models are of another example set.
    """
    labels = np.asarray(labels)
    if len(labels) == 0:
        raise InputError("the utterance", "has zero length: it gives no video frame to animate",
                         "give speech at least one video frame long (34 ms at 29.97 fps)")
    if model.dimensions != example_count:
        raise InputError(where, f"models {model.dimensions} example weights, the examples are {example_count}",
                         "solve the corpus animation with these examples and train the speech model again")
    return model.predict(labels, fps, audio_features.for_model(model, audio_path, len(labels), fps, where))


def with_background_upper_face(weights, upper_face, corpus_weights, corpus_labels):
    """Speech's example weights with the eyes and brows of the corpus frames behind the face video.

    The phones say nothing about blinks: the upper-face examples take the weights the corpus animation gave the
    frames :func:`talkmesh.mmm.phones.background_frames` picks, so the meshes blink where the synthesized face
    video does.

    Parameters
    ----------
    weights : (T, k) float64
        Synthesized from the phones (:func:`synthesize_weights`).
    upper_face : (k,) bool
        From :func:`upper_face_examples`.
    corpus_weights : (Tc, k) float64
    corpus_labels : (Tc,) str

    Returns
    -------
    (T, k) float64
    """
    weights = np.array(weights, dtype=np.float64)
    picks = background_frames(corpus_labels, len(weights))
    weights[:, upper_face] = np.asarray(corpus_weights, dtype=np.float64)[picks][:, upper_face]
    return weights


def speech_weights(prepared, model, labels, corpus_weights, corpus_labels, where="the speech model", fps=None,
                   audio_path=None):
    """An utterance's example weights: :func:`synthesize_weights`, then :func:`with_background_upper_face`, each
    example's weight held within the range the corpus animation gave it.

    Parameters
    ----------
    prepared : dict
        The example set (:func:`talkmesh.meshik.animate.load_prepared`).
    model : talkmesh.mmm.phone_window.PhoneWindowModel or talkmesh.mmm.trajectory.PhonemeModels
    labels : (T,) str
    corpus_weights : (Tc, k) float64
    corpus_labels : (Tc,) str
    fps : float, optional
        The frames' rate (:func:`synthesize_weights`); ``audio_path`` the utterance's audio (there too).

    Returns
    -------
    (T, k) float64
    """
    weights = synthesize_weights(model, labels, len(prepared["vertices"]), where, fps, audio_path)
    weights = with_background_upper_face(weights, upper_face_examples(prepared), corpus_weights, corpus_labels)
    # no example beyond what the corpus animation itself gave it: a regression or a smoother overshoots a little
    # (the demo's trajectories dip below 0 in most frames), which a blendshape rig cannot hold, so the meshes and
    # the glTF/ARKit weights agree; on the demo's held-out sentences the lip error falls by 0.002-0.007 points
    corpus_weights = np.asarray(corpus_weights, dtype=np.float64)
    return np.clip(weights, corpus_weights.min(axis=0), corpus_weights.max(axis=0))


def blend_meshes(prepared, weights):
    """The examples blended by each frame's weights, every frame in one array operation.

    Frame ``t`` is ``reference + sum_j weights[t, j] * (example_j - reference)``: in the linear feature space the
    mesh MeshIK builds from these weights with no handle pulling it (the reference's own weight adds nothing).

    Parameters
    ----------
    prepared : dict
        ``vertices (k, n, 3)`` and ``reference``.
    weights : (T, k) float64

    Returns
    -------
    (T, n, 3) float64
    """
    vertices, reference = prepared["vertices"], int(prepared["reference"])
    weights = np.asarray(weights, dtype=np.float64)
    if weights.ndim != 2 or weights.shape[1] != len(vertices):
        raise ValueError(f"blend_meshes: weights {weights.shape} do not fit {len(vertices)} examples")
    offsets = (vertices - vertices[reference]).reshape(len(vertices), -1)   # (k, 3n)
    return vertices[reference] + (weights @ offsets).reshape(len(weights), -1, 3)


def write_blended_meshes(prepared, weights, out_folder):
    """One ``{frame:06d}.ply`` per row of example weights, each the examples' blend (:func:`blend_meshes`).

    Parameters
    ----------
    prepared : dict
        From :func:`talkmesh.meshik.animate.load_prepared`.
    weights : (T, k) float64
    out_folder : str or Path

    Returns
    -------
    (T, n, 3) float64
        The meshes written.
    """
    meshes = blend_meshes(prepared, weights)
    out_folder = Path(out_folder)
    out_folder.mkdir(parents=True, exist_ok=True)
    progress = Progress(f"meshes {out_folder.parent.name}", len(meshes))
    for frame, mesh in enumerate(meshes):
        write_ply(out_folder / f"{frame:06d}.ply", mesh, prepared["faces"])
        progress.update()
    progress.close()
    return meshes
