"""ARKit blendshape curves: the 52 names, matching a rig's names to them, and the Live Link Face CSV layout.
"""
import re

import numpy as np

from talkmesh.core.errors import InputError
from talkmesh.io.atomic import atomic_path

# The 52 ARKit blendshapes (ARFaceAnchor.BlendShapeLocation raw values) in the column order of Live Link Face's
# CSV takes. Its order follows Unreal's EARFaceBlendShape except that the app writes JawRight before JawLeft and
# MouthRight before MouthLeft; importers match columns by name, so the app's own order is kept.
ARKIT_NAMES = (
    "eyeBlink_L", "eyeLookDown_L", "eyeLookIn_L", "eyeLookOut_L", "eyeLookUp_L", "eyeSquint_L", "eyeWide_L",
    "eyeBlink_R", "eyeLookDown_R", "eyeLookIn_R", "eyeLookOut_R", "eyeLookUp_R", "eyeSquint_R", "eyeWide_R",
    "jawForward", "jawRight", "jawLeft", "jawOpen",
    "mouthClose", "mouthFunnel", "mouthPucker", "mouthRight", "mouthLeft", "mouthSmile_L", "mouthSmile_R",
    "mouthFrown_L", "mouthFrown_R", "mouthDimple_L", "mouthDimple_R", "mouthStretch_L", "mouthStretch_R",
    "mouthRollLower", "mouthRollUpper", "mouthShrugLower", "mouthShrugUpper", "mouthPress_L", "mouthPress_R",
    "mouthLowerDown_L", "mouthLowerDown_R", "mouthUpperUp_L", "mouthUpperUp_R",
    "browDown_L", "browDown_R", "browInnerUp", "browOuterUp_L", "browOuterUp_R",
    "cheekPuff", "cheekSquint_L", "cheekSquint_R", "noseSneer_L", "noseSneer_R", "tongueOut",
)
# Live Link Face appends head and eye rotations; a mesh animation has none (the meshes carry no head pose).
LIVE_LINK_ROTATIONS = ("HeadYaw", "HeadPitch", "HeadRoll", "LeftEyeYaw", "LeftEyePitch", "LeftEyeRoll",
                       "RightEyeYaw", "RightEyePitch", "RightEyeRoll")


def live_link_column(arkit_name):
    """The Live Link Face CSV column of an ARKit name: ``eyeBlink_L`` -> ``EyeBlinkLeft``."""
    name = re.sub(r"_L$", "Left", re.sub(r"_R$", "Right", arkit_name))
    return name[0].upper() + name[1:]


LIVE_LINK_COLUMNS = tuple(live_link_column(name) for name in ARKIT_NAMES)
_ARKIT_LOOKUP = {key.lower(): index for index, name in enumerate(ARKIT_NAMES)
                 for key in (name, live_link_column(name))}


def match_arkit_names(names):
    """Which ARKit blendshape each example drives.

    Names match ARKit's raw values (``eyeBlink_L``), the spelled-out form (``eyeBlinkLeft``) or Live Link Face
    columns (``EyeBlinkLeft``), in any case. Halves of a shape ARKit does not split (the ICT Face Model's
    ``browInnerUp_L``/``_R`` and ``cheekPuff_L``/``_R``) both drive the whole shape, which gets their mean:
    the halves add up to the whole, so equal halves at ``w`` are the whole at ``w``.

    Parameters
    ----------
    names : sequence of k str

    Returns
    -------
    (52, k) float64
        A matrix ``M`` such that ``weights @ M.T`` are the ARKit curves; a row of zeros is a shape no example has.
    """
    matrix = np.zeros((len(ARKIT_NAMES), len(names)))
    for column, name in enumerate(names):
        key = str(name).lower()
        index = _ARKIT_LOOKUP.get(key)
        if index is None:
            half = re.fullmatch(r"(.+?)(_l|_r|left|right)", key)
            index = _ARKIT_LOOKUP.get(half.group(1)) if half else None
        if index is not None:
            matrix[index, column] = 1.0
    counts = matrix.sum(axis=1, keepdims=True)
    return np.divide(matrix, counts, out=matrix, where=counts > 0)


def live_link_timecode(frame, fps):
    """SMPTE non-drop-frame timecode ``HH:MM:SS:FF.mmm`` of a frame, as Live Link Face writes it.

    Frames are counted at the nominal integer rate (30 for 29.97), the convention of non-drop-frame timecode.
    """
    nominal = max(int(round(fps)), 1)
    seconds, frames = divmod(int(frame), nominal)
    minutes, seconds = divmod(seconds, 60)
    hours, minutes = divmod(minutes, 60)
    return f"{hours:02d}:{minutes:02d}:{seconds:02d}:{frames:02d}.000"


def arkit_columns(names, where="meshes.examples"):
    """The examples that carry ARKit names, one CSV column each, in Live Link Face's column order.

    An example matches an ARKit shape by its raw value (``eyeBlink_L``), the spelled-out form (``eyeBlinkLeft``)
    or its Live Link Face column (``EyeBlinkLeft``), in any case, and is written under the Live Link Face
    spelling. The halves of a shape ARKit keeps whole (the ICT Face Model's ``browInnerUp_L``/``_R`` and
    ``cheekPuff_L``/``_R``) keep a column each (``BrowInnerUpLeft``, ``BrowInnerUpRight``) where the whole shape's
    column would be, left before right. So the ICT Face Model's 53 ARKit-named expressions (ARKit's 52 without
    ``tongueOut``, two of them split) give 53 columns, and its four others (``cheekRaiser_L``, ``PupilDilate_R``,
    ...) none.

    Parameters
    ----------
    names : sequence of k str
        The examples' names.
    where : str
        Where the names came from, for the error message.

    Returns
    -------
    list of (str, int)
        ``(column, example index)`` pairs.

    Raises
    ------
    InputError
        When two examples name the same ARKit shape (``eyeBlink_L`` and ``EyeBlinkLeft``).
    """
    keyed, seen = [], {}
    for index, name in enumerate(names):
        key = str(name).lower()
        whole, side, suffix = _ARKIT_LOOKUP.get(key), 0, ""
        if whole is None:
            half = re.fullmatch(r"(.+?)(_l|_r|left|right)", key)
            whole = _ARKIT_LOOKUP.get(half.group(1)) if half else None
            if whole is None:
                continue
            side, suffix = (1, "Left") if half.group(2) in ("_l", "left") else (2, "Right")
        column = live_link_column(ARKIT_NAMES[whole]) + suffix
        if column in seen:
            raise InputError(where, f"examples {seen[column]!r} and {name!r} both name the ARKit shape {column}",
                             "keep one mesh per ARKit shape")
        seen[column] = str(name)
        keyed.append((whole, side, column, index))
    return [(column, index) for _, _, column, index in sorted(keyed)]


def _write_take(path, columns, curves, fps, trailing=()):
    """A CSV in Live Link Face's layout: ``Timecode,BlendShapeCount,<columns>,<trailing>``, one row per frame."""
    count = len(columns) + len(trailing)
    zeros = "".join(",0" for _ in trailing)
    lines = [",".join(("Timecode", "BlendShapeCount", *columns, *trailing))]
    for frame, row in enumerate(curves):
        values = ",".join(f"{value:.8f}" for value in row)
        lines.append(f"{live_link_timecode(frame, fps)},{count},{values}{zeros}")
    with atomic_path(path) as temporary:
        temporary.write_text("\n".join(lines) + "\n", encoding="utf-8")


def _check_weights(weights, names):
    weights = np.asarray(weights, dtype=np.float64)
    if weights.ndim != 2 or weights.shape[1] != len(names):
        raise ValueError(f"weights {weights.shape} do not match {len(names)} names")
    return weights


def _no_arkit_names(names, where):
    return InputError(where, f"no example is named as an ARKit blendshape (names such as {list(names)[:3]})",
                      "name the examples as ARKit blendshapes (jawOpen, eyeBlink_L, ...) or turn the CSV export off")


def write_arkit_csv(path, weights, names, fps, where="meshes.examples"):
    """Write the rig's ARKit curves: one row per frame, one column per ARKit-named example.

    The layout is the Live Link Face app's (``Timecode,BlendShapeCount,EyeBlinkLeft,...``, timecode
    ``HH:MM:SS:FF.mmm``), with the rig's own ARKit shapes as columns (:func:`arkit_columns`): 53 for the ICT Face
    Model, whose brow-inner-up and cheek-puff come in halves; ``BlendShapeCount`` is the number of columns. Each
    value is that example's fitted weight, clipped to ARKit's range [0, 1]. :func:`write_live_link_csv` writes the
    app's fixed 52-shape take instead.

    Parameters
    ----------
    path : str or Path
    weights : (T, k) float
    names : sequence of k str
        The examples' names.
    fps : float
        Frame rate of the timecode.
    where : str
        Where the names came from, for the error message.

    Returns
    -------
    int
        The number of ARKit columns written.

    Raises
    ------
    InputError
        When no name is an ARKit blendshape name, or two name the same one.
    """
    weights = _check_weights(weights, names)
    columns = arkit_columns(names, where)
    if not columns:
        raise _no_arkit_names(names, where)
    curves = np.clip(weights[:, [index for _, index in columns]], 0.0, 1.0)
    _write_take(path, [column for column, _ in columns], curves, fps)
    return len(columns)


def write_live_link_csv(path, weights, names, fps, where="meshes.examples"):
    """Write blendshape curves as a Live Link Face CSV take, the layout Unreal's LiveLinkFaceImporter reads.

    The header is ``Timecode,BlendShapeCount,EyeBlinkLeft,EyeLookDownLeft,...,TongueOut,HeadYaw,...,RightEyeRoll``
    (ARKit's 52 shapes and 9 rotations, ``BlendShapeCount`` 61, as the app writes); a shape split in halves gets
    their mean (:func:`match_arkit_names`), shapes no example drives and the rotations are 0 (the meshes carry no
    head pose); values are clipped to [0, 1].

    Returns
    -------
    int
        How many of the 52 ARKit columns an example drives.

    Raises
    ------
    InputError
        When no name is an ARKit blendshape name.
    """
    weights = _check_weights(weights, names)
    matrix = match_arkit_names(names)
    driven = int((matrix.sum(axis=1) > 0).sum())
    if driven == 0:
        raise _no_arkit_names(names, where)
    _write_take(path, LIVE_LINK_COLUMNS, np.clip(weights @ matrix.T, 0.0, 1.0), fps, LIVE_LINK_ROTATIONS)
    return driven
