"""What animators take away: blendshape curves fitted to the MeshIK meshes, ARKit CSV, and the lip-sync timeline.

- :func:`fit_blend_weights` explains each frame's mesh as the neutral plus a bounded blend of the example
  offsets (bounded least squares), which is what a ``.glb`` morph animation and an ARKit curve file carry;
  the fit error says how much of the MeshIK mesh such a rig can reproduce.
- :func:`write_arkit_csv` writes those curves with one column per ARKit-named example (53 for the ICT Face
  Model) and :func:`write_live_link_csv` as the fixed 52-shape take of Epic's Live Link Face app, which Unreal's
  LiveLinkFaceImporter, Blender add-ons and Unity importers read; both in the app's CSV layout.
- :func:`write_timeline` writes the words, ARPAbet phones and the 15 Oculus/Meta visemes of an alignment.

Mesh files are written by :mod:`talkmesh.io.usd` and :mod:`talkmesh.io.gltf`; :func:`export_glb` ties the
fit to the ``.glb`` writer for the workflow.
"""
import dataclasses
import json
import re

import numpy as np
import scipy.linalg
import scipy.optimize

from talkmesh.errors import InputError
from talkmesh.io.atomic import atomic_path
from talkmesh.io.gltf import write_glb
from talkmesh.io.records import write_npz
from talkmesh.io.textgrid import SILENCE
from talkmesh.io.usd import count_frames, iterate_mesh_frames
from talkmesh.progress import Progress

# --------------------------------------------------------------------------------------------------------------
# Blendshape weights


@dataclasses.dataclass(frozen=True)
class BlendshapeBasis:
    """A neutral mesh and the offsets of the example expressions from it.

    Attributes
    ----------
    neutral : (n, 3) float64
    offsets : (k, n, 3) float64
        Example minus neutral, one per expression.
    names : tuple of k str
        The expressions' names (``jawOpen``, ``eyeBlink_L``, ...).
    faces : (m, 3) int64
    """

    neutral: np.ndarray
    offsets: np.ndarray
    names: tuple
    faces: np.ndarray


def blendshape_basis(names, vertices, faces, reference):
    """Split an example set into its neutral and the offsets of the other examples.

    Parameters
    ----------
    names : sequence of k + 1 str
    vertices : (k + 1, n, 3) float
    faces : (m, 3) int
    reference : int
        Index of the neutral example.

    Returns
    -------
    BlendshapeBasis
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    reference = int(reference)
    keep = [index for index in range(len(vertices)) if index != reference]
    return BlendshapeBasis(neutral=vertices[reference], offsets=vertices[keep] - vertices[reference],
                           names=tuple(str(names[index]) for index in keep), faces=np.asarray(faces, dtype=np.int64))


def load_blendshape_basis(path):
    """The basis of a prepared example set (``results/meshik/examples.npz``: names, vertices, faces, reference)."""
    try:
        with np.load(path) as archive:
            return blendshape_basis(archive["names"], archive["vertices"], archive["faces"], archive["reference"])
    except (OSError, KeyError, ValueError) as error:
        raise InputError(path, f"is not a prepared example set ({error})", "rerun the meshik_prepare rule") from None


FIT_ERROR_DTYPE = np.dtype([("max", np.float64), ("mean", np.float64)])
_FIT_CHUNK = 64


def fit_blend_weights(meshes, neutral, offsets, bounds=(0.0, 1.0)):
    """Blendshape weights that best reproduce each frame's mesh, by bounded least squares.

    Frame ``t`` is fitted as ``neutral + sum_j weights[t, j] * offsets[j]`` minimizing the sum of squared vertex
    errors with ``bounds[0] <= weights <= bounds[1]``. The ``(3n, k)`` offsets matrix is factored once,
    ``A = Q R``, so each frame is a ``(k, k)`` problem ``min |R w - Q^T b|`` (the same minimizer), solved by an
    active-set iteration warm-started from the previous frame, with scipy's BVLS
    (``scipy.optimize.lsq_linear``) when that does not settle.

    Parameters
    ----------
    meshes : (T, n, 3) float, iterable of (n, 3) float, or a folder of ``{frame:06d}.ply``
        The frames to fit, streamed one at a time.
    neutral : (n, 3) float
    offsets : (k, n, 3) float
        Example minus neutral.
    bounds : (float, float) or ((k,), (k,))
        Lower and upper weight bounds; ``(0, 1)`` is the blendshape convention, ``(-inf, inf)`` unbounded.

    Returns
    -------
    weights : (T, k) float64
    fit_error : (T,) structured array of FIT_ERROR_DTYPE
        Per frame, ``fit_error["max"]`` the largest and ``fit_error["mean"]`` the mean distance between a vertex
        and its fitted position, in the meshes' units (centimetres for the rig).

    Raises
    ------
    InputError
        When a frame's vertex count differs from the neutral's, or it holds NaN (the frame is named).
    """
    neutral = np.asarray(neutral, dtype=np.float64)
    offsets = np.asarray(offsets, dtype=np.float64)
    vertex_count, shape_count = len(neutral), len(offsets)
    if offsets.ndim != 3 or offsets.shape[1:] != neutral.shape:
        raise ValueError(f"offsets must be (k, {vertex_count}, 3), got {offsets.shape}")
    lower, upper = (np.broadcast_to(np.asarray(bound, dtype=np.float64), (shape_count,)) for bound in bounds)
    if (lower > upper).any():
        raise ValueError(f"bounds {bounds} have a lower bound above the upper one")
    basis = offsets.reshape(shape_count, -1).T                      # (3n, k)
    q, r = np.linalg.qr(basis)                                      # reduced: q (3n, k), r (k, k)
    weights, errors = [], []
    previous = np.clip(np.zeros(shape_count), lower, upper)
    progress = Progress("blendshape fit", count_frames(meshes))
    chunk = []
    frames = iterate_mesh_frames(meshes)
    while True:
        # Frames go through the big products a chunk at a time: one matrix product per chunk instead of one
        # matrix-vector product per frame, which threaded BLAS makes slow on a busy machine.
        for where, vertices in frames:
            if vertices.shape != neutral.shape:
                raise InputError(where, f"has {len(vertices)} vertices, the example meshes have {vertex_count}",
                                 "fit the meshes against the example set they were solved with")
            chunk.append((vertices - neutral).ravel())
            if len(chunk) == _FIT_CHUNK:
                break
        if not chunk:
            break
        targets = np.array(chunk).T                                 # (3n, c)
        projected = q.T @ targets                                   # (k, c)
        solutions = np.empty_like(projected)
        for column in range(projected.shape[1]):
            solution = _solve_bounded(r, projected[:, column], lower, upper, previous)
            if solution is None:
                solution = scipy.optimize.lsq_linear(r, projected[:, column], bounds=(lower, upper), method="bvls").x
            solutions[:, column] = previous = solution
        distance = np.linalg.norm((basis @ solutions - targets).T.reshape(len(chunk), vertex_count, 3), axis=2)
        weights.extend(solutions.T)
        errors.extend(zip(distance.max(axis=1), distance.mean(axis=1)))
        progress.update(len(chunk))
        chunk = []
    progress.close()
    return np.array(weights).reshape(-1, shape_count), np.array(errors, dtype=FIT_ERROR_DTYPE)


def _solve_bounded(r, c, lower, upper, start, max_iterations=25):
    """Minimize ``|r w - c|`` over ``lower <= w <= upper`` by a primal-dual active-set iteration, or return None.

    Consecutive frames of an animation mostly share which weights sit at a bound, so starting from the previous
    frame's weights the guess of the bound set (weights whose coordinate-Newton step leaves the box) is usually
    right after one or two small solves. The problem is convex, so a point meeting the optimality (KKT) conditions
    is the optimum; when the iteration cycles or runs long it gives up and the caller uses scipy's BVLS.
    """
    curvature = np.maximum(np.einsum("ij,ij->j", r, r), 1e-300)   # diag(r^T r)
    tolerance = 1e-9 * (np.abs(r.T @ c).max() + 1e-300)
    weights = np.clip(start, lower, upper)
    seen = set()
    for _ in range(max_iterations):
        gradient = r.T @ (r @ weights - c)
        trial = weights - gradient / curvature
        at_lower, at_upper = trial <= lower, trial >= upper
        key = (at_lower.tobytes(), at_upper.tobytes())
        if key in seen:
            return None
        seen.add(key)
        fixed, free = at_lower | at_upper, ~(at_lower | at_upper)
        weights = np.where(at_lower, lower, np.where(at_upper, upper, 0.0))
        if free.any():
            weights[free] = np.linalg.lstsq(r[:, free], c - r[:, fixed] @ weights[fixed], rcond=None)[0]
        gradient = r.T @ (r @ weights - c)
        feasible = (weights[free] >= lower[free]).all() and (weights[free] <= upper[free]).all()
        if feasible and not (gradient[at_lower] < -tolerance).any() and not (gradient[at_upper] > tolerance).any():
            return weights
    return None


def summarize_fit_error(fit_error):
    """Flat figures of a fit for ``results/metrics``: the largest and the mean vertex distance over all frames.

    Returns
    -------
    dict
        ``fit_error_max`` (largest vertex distance in any frame) and ``fit_error_mean`` (mean vertex distance over
        frames and vertices), both in the meshes' units.
    """
    return {"fit_error_max": float(fit_error["max"].max()), "fit_error_mean": float(fit_error["mean"].mean())}


def export_glb(glb_path, meshes, examples_path, fps, weights_path=None, interpolation="LINEAR", bounds=(0.0, 1.0)):
    """Fit blendshape weights to an animation and write them as a ``.glb`` morph animation.

    Parameters
    ----------
    glb_path : str or Path
    meshes : str, Path or (T, n, 3) float
        The animation (a folder of ``{frame:06d}.ply``).
    examples_path : str or Path
        The prepared example set (``results/meshik/examples.npz``).
    fps : float
    weights_path : str or Path, optional
        Also save ``weights (T, k)``, ``names (k,)``, ``fit_error_max (T,)``, ``fit_error_mean (T,)`` and ``fps``
        as an npz, for :func:`write_arkit_csv` and the Blender check.

    Returns
    -------
    dict
        :func:`summarize_fit_error` figures and ``frame_count``.
    """
    basis = load_blendshape_basis(examples_path)
    weights, fit_error = fit_blend_weights(meshes, basis.neutral, basis.offsets, bounds=bounds)
    write_glb(glb_path, basis.neutral, basis.faces, basis.offsets, basis.names, weights, fps,
              interpolation=interpolation)
    if weights_path is not None:
        write_npz(weights_path, {"weights": weights, "names": np.array(basis.names), "fps": np.float64(fps),
                                 "fit_error_max": fit_error["max"], "fit_error_mean": fit_error["mean"]})
    return {**summarize_fit_error(fit_error), "frame_count": len(weights)}


# --------------------------------------------------------------------------------------------------------------
# ARKit curves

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


# --------------------------------------------------------------------------------------------------------------
# Phoneme and viseme timeline

# The 15 visemes of the Oculus/Meta Lipsync SDK (also Ready Player Me's and many avatar SDKs' viseme morphs).
VISEMES = ("sil", "PP", "FF", "TH", "DD", "kk", "CH", "SS", "nn", "RR", "aa", "E", "ih", "oh", "ou")

# ARPAbet (CMUdict's 39 phones) to those visemes. Vowels go by the mouth shape they start with; /h/ takes the
# back-consonant shape (as Amazon Polly's viseme set does), /j/ the spread ih and /w/ the rounded ou.
ARPABET_TO_VISEME = {
    "P": "PP", "B": "PP", "M": "PP",
    "F": "FF", "V": "FF",
    "TH": "TH", "DH": "TH",
    "T": "DD", "D": "DD",
    "K": "kk", "G": "kk", "NG": "kk", "HH": "kk",
    "CH": "CH", "JH": "CH", "SH": "CH", "ZH": "CH",
    "S": "SS", "Z": "SS",
    "N": "nn", "L": "nn",
    "R": "RR", "ER": "RR",
    "AA": "aa", "AE": "aa", "AH": "aa", "AY": "aa", "AW": "aa",
    "EH": "E", "EY": "E",
    "IH": "ih", "IY": "ih", "Y": "ih",
    "AO": "oh", "OW": "oh", "OY": "oh",
    "UH": "ou", "UW": "ou", "W": "ou",
    SILENCE: "sil",
}


def _fill_silence(segments, duration_s):
    """The segments with every gap (and the lead-in and tail) labelled SIL, so the tier covers the audio."""
    filled, time_s = [], 0.0
    for segment in segments:
        if segment.start_s > time_s + 1e-9:
            filled.append((time_s, segment.start_s, SILENCE))
        filled.append((segment.start_s, segment.end_s, segment.label))
        time_s = max(time_s, segment.end_s)
    if duration_s > time_s + 1e-9:
        filled.append((time_s, duration_s, SILENCE))
    return filled


def build_timeline(alignment, viseme_of=ARPABET_TO_VISEME, where="the alignment"):
    """Words, phones and visemes of an alignment as start/end/label intervals.

    Parameters
    ----------
    alignment : talkmesh.io.textgrid.Alignment
    viseme_of : mapping or callable
        ARPAbet phone (no stress digit) to viseme label.
    where : str
        The alignment's file, for the error message.

    Returns
    -------
    dict
        ``words``, ``phones`` (silence filled in as ``SIL``) and ``visemes`` (silence as ``sil``, neighbouring
        phones of one viseme merged), each a list of ``{"start_s", "end_s", "label"}``.

    Raises
    ------
    InputError
        When a phone has no viseme.
    """
    lookup = viseme_of.get if hasattr(viseme_of, "get") else viseme_of
    phones = _fill_silence(alignment.phones, alignment.duration_s)
    visemes = []
    for start_s, end_s, label in phones:
        viseme = lookup(re.sub(r"\d$", "", label.upper()))
        if viseme is None:
            raise InputError(where, f"phone {label!r} at {start_s:.3f} s has no viseme",
                             "use ARPAbet phones, or pass a viseme_of table that covers it")
        if visemes and visemes[-1][2] == viseme and abs(visemes[-1][1] - start_s) < 1e-9:
            visemes[-1] = (visemes[-1][0], end_s, viseme)
        else:
            visemes.append((start_s, end_s, viseme))

    def intervals(rows):
        return [{"start_s": round(float(start_s), 6), "end_s": round(float(end_s), 6), "label": label}
                for start_s, end_s, label in rows]

    words = [(word.start_s, word.end_s, word.label) for word in alignment.words]
    return {"words": intervals(words), "phones": intervals(phones), "visemes": intervals(visemes)}


def write_timeline(tsv_path, json_path, alignment, viseme_of=ARPABET_TO_VISEME, where="the alignment"):
    """Write the word, phone and viseme timeline as TSV and JSON.

    The TSV has the columns ``tier start_s end_s label`` (tiers ``word``, ``phone``, ``viseme``, in that order,
    each in time order). The JSON is ``{"duration_s", "viseme_set", "words", "phones", "visemes"}`` with the
    intervals of :func:`build_timeline`. Times are seconds from the start of the audio.

    Returns
    -------
    dict
        The timeline written.
    """
    timeline = build_timeline(alignment, viseme_of, where)
    rows = ["tier\tstart_s\tend_s\tlabel"]
    for tier, key in (("word", "words"), ("phone", "phones"), ("viseme", "visemes")):
        rows += [f"{tier}\t{item['start_s']:.6f}\t{item['end_s']:.6f}\t{item['label']}" for item in timeline[key]]
    document = {"duration_s": float(alignment.duration_s),
                "viseme_set": list(VISEMES) if viseme_of is ARPABET_TO_VISEME else None, **timeline}
    with atomic_path(tsv_path) as temporary:
        temporary.write_text("\n".join(rows) + "\n", encoding="utf-8")
    with atomic_path(json_path) as temporary:
        temporary.write_text(json.dumps(document, indent=1) + "\n", encoding="utf-8")
    return timeline


def animation_fps(fps, track_path=None):
    """The frame rate of an animation: given, or the rate of the video its track came from."""
    if fps is not None:
        return float(fps)
    with np.load(track_path) as track:
        return float(track["fps"])
