"""Blender as a client of the exports: a ``.blend`` and FBX made by Blender, and the exports opened in Blender.

Blender's Python module (``bpy`` 4.5 LTS) requires numpy < 2, talkmesh numpy 2, so Blender runs in its own
environment (``bash tools/blender/install.sh`` makes ``tools/blender/venv``) and is driven through a subprocess:
:mod:`talkmesh.export.blender_scene` is the script it runs. Which Python has Blender: the ``python`` argument (the
workflow's ``export.blender_python``), else ``TALKMESH_BLENDER_PYTHON``, else ``tools/blender/venv/bin/python``.
"""
import contextlib
import json
import logging
import os
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from talkmesh.core.errors import InputError
from talkmesh.io.atomic import atomic_path

log = logging.getLogger("talkmesh")

SCENE_SCRIPT = Path(__file__).with_name("blender_scene.py")
DEFAULT_PYTHON = Path(__file__).resolve().parents[2] / "tools" / "blender" / "venv" / "bin" / "python"
INSTALL_HINT = "run `bash tools/blender/install.sh` (Blender 4.5 in its own environment) or set export.blender_python"


def find_blender_python(python=None):
    """The Python interpreter that has Blender's ``bpy``, or None when there is none.

    Parameters
    ----------
    python : str or Path, optional
        An explicit interpreter; otherwise ``TALKMESH_BLENDER_PYTHON`` or ``tools/blender/venv/bin/python``.
    """
    for candidate in (python, os.environ.get("TALKMESH_BLENDER_PYTHON"), DEFAULT_PYTHON):
        if candidate and Path(candidate).is_file():
            return Path(candidate)
    return None


def run_blender(request, python=None, timeout_s=600):
    """Run one request of :mod:`talkmesh.export.blender_scene` in Blender's Python and return its JSON answer.

    Raises
    ------
    InputError
        When no Blender Python is found.
    RuntimeError
        When Blender fails; the message ends with its last output lines.
    """
    interpreter = find_blender_python(python)
    if interpreter is None:
        raise InputError(python or "Blender's Python", "was not found (bpy is not installed)", INSTALL_HINT)
    with tempfile.TemporaryDirectory(prefix="talkmesh-blender-") as scratch:
        scratch = Path(scratch)
        answer = scratch / "answer.json"
        request_path = scratch / "request.json"
        request_path.write_text(json.dumps({**request, "out": str(answer)}))
        start = time.monotonic()
        # -I: the script's folder (talkmesh/, which has an io package) must not shadow the standard library
        result = subprocess.run([str(interpreter), "-I", str(SCENE_SCRIPT), str(request_path)], capture_output=True,
                                text=True, timeout=timeout_s)
        if result.returncode != 0 or not answer.is_file():
            tail = "\n".join((result.stdout + result.stderr).strip().splitlines()[-15:])
            raise RuntimeError(f"Blender ({interpreter}) failed on {request['action']}: {tail}")
        log.info(f"blender {request['action']}: {time.monotonic() - start:.1f} s")
        document = json.loads(answer.read_text())
        for name in ("world", "local"):
            array = answer.with_name(f"answer_{name}.npy")
            if array.is_file():
                document[name] = np.load(array)
        return document


def inspect_in_blender(path, frames, scene_fps=None, at_keys=False, python=None):
    """Import a ``.glb``, USD or FBX file into an empty Blender scene (or open a ``.blend``) and read back what
    Blender made of it.

    Parameters
    ----------
    path : str or Path
    frames : sequence of int
        Blender frames at which to evaluate the mesh, or with ``at_keys`` indices into the animation's keys.
    scene_fps : float, optional
        The scene's frame rate before import (Blender's default is 24); the glTF add-on times keys by it.
    at_keys : bool
        Evaluate at the frames where the shape-key animation's keys ``frames`` sit.
    python : str or Path, optional
        Blender's Python (see :func:`find_blender_python`).

    Returns
    -------
    dict
        ``blender`` (version), ``modifiers``, ``shape_keys`` (names, ``Basis`` first), ``scene_fps``,
        ``scene_fps_base``, ``scene_rate`` (frames per second), ``frame_start``, ``frame_end``, ``key_frames``
        (frames of the first shape key's keys), ``evaluated_frames``, ``matrix_world`` (4 x 4), ``world`` and
        ``local``: ``(len(frames), n, 3) float32`` evaluated vertex positions in Blender's world (z up, metres
        after the importers' unit conversion) and in the object's own frame; ``sound_strips`` (``frame_start``,
        ``packed``, ``duration_frames`` of each).
    """
    request = {"action": "inspect", "path": str(Path(path).resolve()), "frames": [int(frame) for frame in frames],
               "scene_fps": scene_fps, "at_keys": bool(at_keys)}
    return run_blender(request, python=python)


def blender_to_rig(points, meters_per_unit=0.01):
    """Blender world points (z up, metres) in the rig's frame (y up, z toward the viewer, rig units).

    Both Blender importers turn a y-up file z-up the same way: rig ``(x, y, z)`` is Blender ``(x, -z, y)``.

    Parameters
    ----------
    points : (..., 3) float

    Returns
    -------
    (..., 3) float64
    """
    points = np.asarray(points, dtype=np.float64)
    return np.stack([points[..., 0], points[..., 2], -points[..., 1]], axis=-1) / meters_per_unit


def build_blend(glb_path, fps, blend_path=None, fbx_path=None, audio_path=None, python=None):
    """Have Blender make a ``.blend`` and/or FBX of a ``.glb`` morph animation, with the speech audio.

    The ``.blend`` holds the neutral mesh with one shape key per example, their weights keyed on every frame
    of the video (frame 0 is the first), the scene at the video's rate and range, and the audio as a sound strip
    packed into the file. The FBX holds the mesh, its blend shapes and their baked animation (for Maya, Unity,
    Unreal). Both are written atomically.

    Parameters
    ----------
    glb_path : str or Path
        From :func:`talkmesh.export.blendshapes.export_glb`.
    fps : float
        The video rate.
    blend_path, fbx_path, audio_path : str or Path, optional
    python : str or Path, optional
        Blender's Python (see :func:`find_blender_python`).

    Returns
    -------
    dict
        ``frames``, ``shape_keys``, ``scene_rate`` and ``blender`` (version) as Blender reports them.
    """
    if audio_path is not None and not Path(audio_path).is_file():
        raise InputError(audio_path, "does not exist", "give the utterance's audio file, or no audio")
    with contextlib.ExitStack() as stack:
        # atomic_path keeps the suffix, which Blender's writers go by
        blend_temporary = stack.enter_context(atomic_path(blend_path)) if blend_path else None
        fbx_temporary = stack.enter_context(atomic_path(fbx_path)) if fbx_path else None
        request = {"action": "build", "glb": str(Path(glb_path).resolve()), "fps": float(fps),
                   "blend": str(blend_temporary.resolve()) if blend_temporary else None,
                   "fbx": str(fbx_temporary.resolve()) if fbx_temporary else None,
                   "audio": str(Path(audio_path).resolve()) if audio_path else None}
        return run_blender(request, python=python)
