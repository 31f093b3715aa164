"""What animators take away: blendshape curves fitted to the MeshIK meshes, ARKit CSV, and the lip-sync timeline.

- :func:`fit_blend_weights` explains each frame's mesh as the neutral plus a bounded blend of the example
  offsets (bounded least squares), which is what a ``.glb`` morph animation and an ARKit curve file carry;
  the fit error says how much of the MeshIK mesh such a rig can reproduce. Where the meshes are a blend of the
  examples by known weights (speech from the corpus animation), those weights are the curves and nothing is
  fitted (:func:`export_glb_weights`).
- :func:`write_arkit_csv` writes those curves with one column per ARKit-named example (53 for the ICT Face
  Model) and :func:`write_live_link_csv` as the fixed 52-shape take of Epic's Live Link Face app, which Unreal's
  LiveLinkFaceImporter, Blender add-ons and Unity importers read; both in the app's CSV layout.
- :func:`write_timeline` writes the words, ARPAbet phones and the 15 Oculus/Meta visemes of an alignment.

Mesh files are written by :mod:`talkmesh.io.usd` and :mod:`talkmesh.io.gltf`; :func:`export_glb` ties the
fit to the ``.glb`` writer for the workflow.
"""
import dataclasses

import numpy as np

from talkmesh.core.errors import InputError
from talkmesh.core.progress import Progress
from talkmesh.io.gltf import write_glb
from talkmesh.io.records import write_npz
from talkmesh.io.usd import count_frames, iterate_mesh_frames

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
    reference : int
        The neutral's index among the examples it was split from.
    """

    neutral: np.ndarray
    offsets: np.ndarray
    names: tuple
    faces: np.ndarray
    reference: int = 0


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
                           names=tuple(str(names[index]) for index in keep), faces=np.asarray(faces, dtype=np.int64),
                           reference=reference)


def load_blendshape_basis(path):
    """The basis of a prepared example set (``results/meshik/examples.npz``: names, vertices, faces, reference)."""
    try:
        with np.load(path) as archive:
            return blendshape_basis(archive["names"], archive["vertices"], archive["faces"], archive["reference"])
    except (OSError, KeyError, ValueError) as error:
        raise InputError(path, f"is not a prepared example set ({error})", "prepare the example meshes again",
                         stale=path) from None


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
                import scipy.optimize  # rarely needed: kept out of the import of this module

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
    return _write_glb_and_weights(glb_path, basis, weights, fit_error, fps, weights_path, interpolation)


def example_weights_as_blendshapes(weights, reference):
    """Example weights (reference included) as the weights of a :class:`BlendshapeBasis` (reference dropped).

    The examples' blend ``reference + sum_j w_j (example_j - reference)`` is the basis's ``neutral + sum_j w_j
    offsets_j`` over the other examples, with the same weights: the reference's own weight adds nothing.

    Parameters
    ----------
    weights : (T, k + 1) float
    reference : int

    Returns
    -------
    (T, k) float64
    """
    weights = np.asarray(weights, dtype=np.float64)
    return np.delete(weights, int(reference), axis=1)


def export_glb_weights(glb_path, examples, weights, fps, weights_path=None, interpolation="LINEAR", where="weights"):
    """Write a ``.glb`` morph animation from known example weights: the meshes' own, no fit.

    For meshes that are the examples blended by ``weights`` (speech from the corpus animation,
    :func:`talkmesh.meshik.speech.blend_meshes`) the morph weights that reproduce them exactly are those weights
    (the reference's column dropped). They are written clipped to [0, 1], as the ARKit curves are: glTF allows any
    morph weight, but Blender's importer and DCC shape-key sliders hold them to [0, 1], so a negative dip of the
    speech trajectory would look different in each tool; the fit error written is what the clipping moves the
    vertices (zero where no weight leaves [0, 1]; on the tiny demo's first held-out sentence the speech
    trajectory dips below 0 in 86 % of frames, and the clip moves a vertex 2.3 mm at most). A least
    squares fit of the meshes would find the same weights only where the examples' offsets are independent and
    the weights inside the fit's bounds: with the demo rig, whose ``jawLeft`` and ``jawRight`` offsets cancel, it
    gave both 1 where the meshes have both 0.

    Parameters
    ----------
    glb_path : str or Path
    examples : str, Path or BlendshapeBasis
        The prepared example set (``results/meshik/examples.npz``) the weights blend, or its basis.
    weights : (T, k + 1) float
        Every example's weight per frame, the reference's included (:func:`example_weights_as_blendshapes`).
    fps : float
    weights_path : str or Path, optional
        Also save the npz :func:`export_glb` saves (``weights (T, k)``, ``names``, ``fps``, zero fit errors).
    where : str or Path
        Where the weights came from, for messages.

    Returns
    -------
    dict
        As :func:`export_glb`: ``fit_error_max``, ``fit_error_mean`` (of the clipping) and ``frame_count``.
    """
    basis = examples if isinstance(examples, BlendshapeBasis) else load_blendshape_basis(examples)
    weights = np.asarray(weights, dtype=np.float64)
    if weights.ndim != 2 or weights.shape[1] != len(basis.names) + 1:
        raise InputError(where, f"has weights of shape {weights.shape}, the example set has {len(basis.names) + 1} "
                                "examples", "make the weights and the glTF from the same example set")
    blend = example_weights_as_blendshapes(weights, basis.reference)
    clipped = np.clip(blend, 0.0, 1.0)
    fit_error = np.zeros(len(blend), dtype=FIT_ERROR_DTYPE)
    for start in range(0, len(blend), _FIT_CHUNK):  # what the clipping moves each vertex
        moved = np.linalg.norm(np.einsum("tk,knc->tnc", (blend - clipped)[start:start + _FIT_CHUNK], basis.offsets),
                               axis=-1)
        fit_error["max"][start:start + _FIT_CHUNK], fit_error["mean"][start:start + _FIT_CHUNK] = (
            moved.max(axis=1), moved.mean(axis=1))
    return _write_glb_and_weights(glb_path, basis, clipped, fit_error, fps, weights_path, interpolation)


def _write_glb_and_weights(glb_path, basis, weights, fit_error, fps, weights_path, interpolation):
    write_glb(glb_path, basis.neutral, basis.faces, basis.offsets, basis.names, weights, fps,
              interpolation=interpolation)
    if weights_path is not None:
        write_npz(weights_path, {"weights": weights, "names": np.array(basis.names), "fps": np.float64(fps),
                                 "fit_error_max": fit_error["max"], "fit_error_mean": fit_error["mean"]})
    return {**summarize_fit_error(fit_error), "frame_count": len(weights)}


# --------------------------------------------------------------------------------------------------------------
# ARKit curves


# --------------------------------------------------------------------------------------------------------------
# Phoneme and viseme timeline
