"""MeshIK leave-one-out error, and how it grows with noisy targets (issue 5's MeshIK measure).

For each expression of an example set, that expression is held out and the rest (neutral included) are the
examples; its feature vertices give the handle targets, in 3D or x,y only, and the solved mesh is compared with
the held-out one. Reported as % of the face width: the mean over all vertices and over the lip region, and the
largest lip-vertex error, for the linear and the nonlinear space beside two baselines with the same handles, a
harmonic (Laplacian) deformation of the neutral face and a linear blend of the examples fitted to the handles.
The harmonic's lip error over each space's is given as the issue states it, a ratio of means, and per expression:
the ratio of medians, the median of the ratios, and the share of expressions at 2x or more.

Cases: the demo rig (``build_rig(0)``, restricted to the parts that hold a handle, as the workflow solves it) and,
when the real data is present (TALKMESH_DATA, default ../shared/data), the ICT Face Model's face area with 20
mouth and eye expressions, simplified to 3,200 vertices, handles from its 68 landmarks.

The noise study poses the demo rig with a speech-like animation (the studio's coarticulation model on random
phones), adds Gaussian noise to the handles' x,y targets and measures the end-to-end lip error (DESIGN.md: mean over
frames of the largest lip-vertex distance) for hard and soft constraints in both spaces.

Run: python -m benchmarks.meshik_loo  ->  results/benchmarks/meshik_loo.json
"""
import os
import sys

if "numpy" not in sys.modules:  # imported into a process already running (the tests): its threads are set
    for variable in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
        os.environ.setdefault(variable, "1")  # one core, before numpy loads BLAS

import json  # noqa: E402
import time  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from talkmesh.meshik.baselines import harmonic_deform, linear_blend  # noqa: E402
from talkmesh.meshik.solver import MeshIK

REPOSITORY = Path(__file__).resolve().parents[1]
ICT_FACE_VERTICES = 9409
ICT_EXPRESSIONS = ["jawOpen", "mouthClose", "mouthFunnel", "mouthPucker", "mouthSmile_L", "mouthSmile_R",
                   "mouthStretch_L", "mouthStretch_R", "mouthRollLower", "mouthRollUpper", "mouthPress_L",
                   "mouthPress_R", "mouthLowerDown_L", "mouthLowerDown_R", "mouthUpperUp_L", "mouthUpperUp_R",
                   "eyeBlink_L", "eyeBlink_R", "browInnerUp_L", "browDown_L"]
SPACES = ("linear", "nonlinear")
BASELINES = ("harmonic", "linear_blend")


@dataclass
class Case:
    """An example set to measure on.

    Attributes
    ----------
    name : str
    names : tuple of str
        One per example.
    examples : (k, n, 3) float64
    faces : (m, 3) int64
    handles : (h,) int64
    reference : int
        Index of the neutral example.
    lips : (l,) int64
        Vertex ids of the lip region.
    width : float
        Face width (x extent of the neutral face), the unit errors are given in.
    """

    name: str
    names: tuple
    examples: np.ndarray
    faces: np.ndarray
    handles: np.ndarray
    reference: int
    lips: np.ndarray
    width: float


def demo_rig_case(seed=0):
    """The demo rig restricted to the connected parts that hold a handle (eyeballs, teeth, tongue and the mouth
    cavity are left out, as `talkmesh.meshik.animate` solves it)."""
    from talkmesh.meshik.animate import _handle_components
    from talkmesh.studio.rig import build_rig

    rig = build_rig(seed)
    names = ("neutral", *rig.shape_names)
    examples = np.concatenate([rig.neutral[None], rig.neutral[None] + np.stack(list(rig.shapes.values()))])
    kept, faces, handles = _handle_components(len(rig.neutral), np.asarray(rig.faces, np.int64), rig.feature_vertices)
    renumber = -np.ones(len(rig.neutral), np.int64)
    renumber[kept] = np.arange(len(kept))
    lips = renumber[rig.regions["lips"]]
    width = float(np.ptp(rig.neutral[rig.regions["face"], 0]))
    return Case(f"demo_rig_{seed}", names, examples[:, kept], faces, handles, 0, lips[lips >= 0], width)


def ict_case(data, vertex_count=3200, expressions=ICT_EXPRESSIONS):
    """The ICT face area with ``expressions``, simplified to about ``vertex_count`` vertices (None: full)."""
    from talkmesh.io.obj import read_obj
    from talkmesh.meshik.examples import ExampleSet, simplify_examples
    from talkmesh.meshik.feature_vertices import features_from_ibug68
    from talkmesh.studio.real_rig import face_regions

    folder = Path(data) / "meshes" / "ict-facekit"
    neutral, faces = read_obj(folder / "generic_neutral_mesh.obj")
    faces = np.asarray(faces[(faces < ICT_FACE_VERTICES).all(axis=1)], np.int64)
    vertices = [neutral[:ICT_FACE_VERTICES]]
    vertices += [read_obj(folder / "expressions" / f"{name}.obj")[0][:ICT_FACE_VERTICES] for name in expressions]
    names = ("neutral", *expressions)
    examples = ExampleSet(names=names, vertices=np.stack(vertices).astype(np.float64), faces=faces, reference=0)
    landmarks = json.loads((folder / "vertex_indices.json").read_text())["idx_to_landmark_verts"]
    face_area = np.arange(ICT_FACE_VERTICES)
    handles = features_from_ibug68(landmarks, examples.neutral, face_area)
    if vertex_count is not None:
        simplified = simplify_examples(examples, vertex_count, keep=handles)
        examples, handles = simplified.examples, simplified.remap(handles)
    rest = examples.neutral
    lips = face_regions(rest, handles, np.arange(len(rest)))["lips"]
    return Case(f"ict_{len(rest)}", names, examples.vertices, np.asarray(examples.faces, np.int64), handles, 0,
                lips, float(np.ptp(rest[:, 0])))


def vertex_errors(solved, truth, lips, width):
    """Mean, lip-region mean and lip-region largest vertex distance, % of ``width``."""
    distance = 100 * np.linalg.norm(solved - truth, axis=1) / width
    return {"mean": float(distance.mean()), "lip": float(distance[lips].mean()), "lip_max": float(distance[lips].max())}


def leave_one_out(case, spaces=SPACES, columns=(3, 2), heldout=None, **options):
    """Hold out each expression in turn and solve for it from its handles with the others as examples.

    Parameters
    ----------
    case : Case
    spaces : sequence of str
    columns : sequence of int
        3 for 3D targets, 2 for x,y only.
    heldout : sequence of int, optional
        Example indices to hold out (default: every example but the reference).
    **options
        Passed to `MeshIK`.

    Returns
    -------
    dict
        ``{expression: {"<method>_<3d|xy>": {"mean", "lip", "lip_max"}}}`` with methods the spaces and
        :data:`BASELINES`.
    """
    if heldout is None:
        heldout = [index for index in range(len(case.examples)) if index != case.reference]
    rest = case.examples[case.reference]
    rows = {}
    for index in heldout:
        truth = case.examples[index]
        others = [other for other in range(len(case.examples)) if other != index]
        examples = case.examples[others]
        reference = others.index(case.reference)
        row = {}
        for count in columns:
            label = "3d" if count == 3 else "xy"
            targets = truth[case.handles, :count]
            row[f"harmonic_{label}"] = vertex_errors(harmonic_deform(rest, case.faces, case.handles, targets), truth,
                                                     case.lips, case.width)
            blended, _ = linear_blend(examples, case.handles, targets, reference=reference)
            row[f"linear_blend_{label}"] = vertex_errors(blended, truth, case.lips, case.width)
        for space in spaces:
            solver = MeshIK(examples, case.faces, case.handles, reference=reference, space=space, **options)
            for count in columns:
                label = "3d" if count == 3 else "xy"
                solver.reset()
                row[f"{space}_{label}"] = vertex_errors(solver.solve(truth[case.handles, :count]), truth, case.lips,
                                                        case.width)
        rows[case.names[index]] = row
    return rows


def summarize(rows):
    """Mean over held-out expressions of every figure: ``{method: {"mean", "lip", "lip_max"}}``."""
    methods = next(iter(rows.values())).keys()
    return {method: {figure: float(np.mean([row[method][figure] for row in rows.values()]))
                     for figure in ("mean", "lip", "lip_max")} for method in methods}


def speech_animation(shape_names, frames=60, seed=3, fps=29.97):
    """Blendshape weights of a random speech-like performance (the studio's coarticulation and blinks).

    Parameters
    ----------
    shape_names : list of str
        The shape names, in weight order.

    Returns
    -------
    (frames, k) float64
    """
    from talkmesh.studio.articulation import VISEMES, performance_weights

    rng = np.random.default_rng(seed)
    phones, start = [], 0.0
    choices = sorted(phone for phone in VISEMES if phone != "SIL")
    duration = frames / fps
    while start < duration:
        length = rng.uniform(0.06, 0.18)
        phones.append((start, start + length, "SIL" if rng.random() < 0.08 else str(rng.choice(choices))))
        start += length
    times = np.arange(frames) / fps
    return performance_weights(phones, times, list(shape_names), rng)


def noise_study(case, sigmas_cm=(0.0, 0.05, 0.1, 0.2), constraint_weights=(None, 1.0, 0.1, 0.01),
                spaces=SPACES, frames=60, columns=2, seed=5, **options):
    """Lip error of a speech-like animation against noise on the targets.

    ``case`` must be a blendshape set (examples[0] neutral, examples[i] = neutral + shape i at full weight);
    the animation blends them linearly, the solver gets every example.

    Returns
    -------
    dict
        ``{"<space>_<hard|soft_<weight>>": {"<sigma>": {"lip_vertex_error", "lip_mean", "mean"}}}``,
        errors in % of the face width; also ``"harmonic"`` and ``"neutral"`` baselines.
    """
    from talkmesh.report.metrics import lip_vertex_error

    rest = case.examples[case.reference]
    offsets = case.examples - rest
    weights = speech_animation(case.names[1:], frames)
    truth = rest + np.tensordot(weights, offsets[1:], axes=1)                                 # (T, n, 3)
    rng = np.random.default_rng(seed)
    unit_noise = rng.normal(size=(frames, len(case.handles), columns))

    def measure(meshes):
        distance = np.linalg.norm(meshes - truth, axis=-1)
        return {"lip_vertex_error": lip_vertex_error(meshes, truth, case.lips, case.width),
                "lip_mean": float(100 * distance[:, case.lips].mean() / case.width),
                "mean": float(100 * distance.mean() / case.width)}

    results = {"neutral": {"any": measure(np.repeat(rest[None], frames, axis=0))}, "harmonic": {}}
    for sigma in sigmas_cm:
        targets = truth[:, case.handles, :columns] + sigma * unit_noise
        results["harmonic"][str(sigma)] = measure(
            np.stack([harmonic_deform(rest, case.faces, case.handles, frame) for frame in targets]))
    for space in spaces:
        for weight in constraint_weights:
            label = f"{space}_{'hard' if weight is None else f'soft_{weight:g}'}"
            solver = MeshIK(case.examples, case.faces, case.handles, reference=case.reference, space=space,
                            constraint_weight=weight, **options)
            results[label] = {}
            for sigma in sigmas_cm:
                solver.reset()
                targets = truth[:, case.handles, :columns] + sigma * unit_noise
                results[label][str(sigma)] = measure(np.stack([solver.solve(frame) for frame in targets]))
    return results


def format_table(summary):
    lines = [f"{'method':22s} {'mean':>7s} {'lip':>7s} {'lip max':>8s}"]
    for method, figures in summary.items():
        lines.append(f"{method:22s} {figures['mean']:7.3f} {figures['lip']:7.3f} {figures['lip_max']:8.3f}")
    return "\n".join(lines)


def lip_ratios(summary):
    """Harmonic's lip error over each space's, per target kind (the issue asks for at least 2)."""
    return {f"{space}_{label}": summary[f"harmonic_{label}"]["lip"] / summary[f"{space}_{label}"]["lip"]
            for space in SPACES for label in ("3d", "xy") if f"{space}_{label}" in summary}


def per_expression_lip_ratios(rows):
    """The harmonic-over-space lip comparison summarized per expression instead of as a ratio of means:
    ``{"<space>_<3d|xy>": {"ratio_of_medians", "median_of_ratios", "share_at_least_2x"}}``."""
    ratios = {}
    for method in next(iter(rows.values())):
        space, label = method.rsplit("_", 1)
        if space not in SPACES:
            continue
        harmonic = np.array([row[f"harmonic_{label}"]["lip"] for row in rows.values()])
        solved = np.array([row[method]["lip"] for row in rows.values()])
        ratios[method] = {"ratio_of_medians": float(np.median(harmonic) / np.median(solved)),
                          "median_of_ratios": float(np.median(harmonic / solved)),
                          "share_at_least_2x": float(np.mean(harmonic >= 2 * solved))}
    return ratios


def main():
    from benchmarks.common import write_result

    figures = {}
    cases = [demo_rig_case(0)]
    data = Path(os.environ.get("TALKMESH_DATA", REPOSITORY.parent / "shared" / "data"))
    if (data / "meshes" / "ict-facekit").is_dir():
        cases.append(ict_case(data))
    for case in cases:
        start = time.perf_counter()
        rows = leave_one_out(case)
        summary = summarize(rows)
        print(f"{case.name}: {case.examples.shape[1]} vertices, {len(case.examples)} examples, "
              f"{len(case.handles)} handles, face width {case.width:.2f}\n{format_table(summary)}", flush=True)
        figures[case.name] = {"vertices": int(case.examples.shape[1]), "examples": int(len(case.examples)),
                              "handles": int(len(case.handles)), "face_width": case.width,
                              "summary": summary, "harmonic_over_space_lip_ratio": lip_ratios(summary),
                              "harmonic_over_space_lip_per_expression": per_expression_lip_ratios(rows),
                              "per_expression": rows, "seconds": time.perf_counter() - start}
        # the drive path's weight bounds: no expression may be subtracted, which leave-one-out of a blendshape
        # set needs (mouthLeft is about minus mouthRight), so this is the harder case for the bounded solve
        bounded = summarize(leave_one_out(case, weight_bounds=(0, 1)))
        print(f"{case.name}, weights bounded to [0, 1]:\n{format_table(bounded)}", flush=True)
        figures[case.name]["weights_0_to_1"] = {"summary": bounded,
                                                "harmonic_over_space_lip_ratio": lip_ratios(bounded)}
    start = time.perf_counter()
    figures["noise_demo_rig_xy"] = noise_study(cases[0])
    figures["noise_demo_rig_xy"]["seconds"] = time.perf_counter() - start
    write_result("meshik_loo", figures)


if __name__ == "__main__":
    main()
