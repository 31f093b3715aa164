"""MeshIK speed on one core: factorization, linear and nonlinear frames per second.

Cases: a synthetic sheet (3,200 vertices, 20 examples, 48 handles), and when the real data is present
(TALKMESH_DATA, default ../shared/data) the ICT face area simplified to 3,200 vertices and at its full
9,409 vertices, with 20 expressions plus neutral and 48 of the Multi-PIE landmark vertices as handles.
The frames are a smooth random walk of blendshape weights, so consecutive targets move as in an animation.

Run: python benchmarks/meshik.py  ->  prints a table and writes results/benchmarks/meshik.json
"""
import os

for variable in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[variable] = "1"  # one core, before numpy loads BLAS

import json  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from talkmesh.io.atomic import atomic_path  # noqa: E402
from talkmesh.io.obj import read_obj  # noqa: E402
from talkmesh.meshik.examples import ExampleSet, simplify_examples  # noqa: E402
from talkmesh.meshik.solver import MeshIK  # noqa: E402

try:
    from threadpoolctl import threadpool_limits
    threadpool_limits(1)
except ImportError:
    pass

REPOSITORY = Path(__file__).resolve().parents[1]
OUTPUT = REPOSITORY / "results" / "benchmarks" / "meshik.json"
FRAMES = 60
ICT_FACE_VERTICES = 9409
ICT_EXPRESSIONS = ["jawOpen", "mouthClose", "mouthFunnel", "mouthPucker", "mouthSmile_L", "mouthSmile_R",
                   "mouthStretch_L", "mouthStretch_R", "mouthRollLower", "mouthRollUpper", "mouthPress_L",
                   "mouthPress_R", "mouthLowerDown_L", "mouthLowerDown_R", "mouthUpperUp_L", "mouthUpperUp_R",
                   "eyeBlink_L", "eyeBlink_R", "browInnerUp_L", "browDown_L"]
# Multi-PIE 68 landmarks kept as handles: jaw 5, brows 6, nose 5, eyes 12, outer lips 12, inner lips 8.
ICT_LANDMARKS = [0, 4, 8, 12, 16, 17, 19, 21, 22, 24, 26, 27, 30, 31, 33, 35, *range(36, 68)]


def synthetic_case(columns=64, rows=50, expression_count=20, handle_count=48, seed=0):
    """A bumpy sheet with smooth random bends, bulges and stretches as expressions."""
    rng = np.random.default_rng(seed)
    x, y = np.meshgrid(np.linspace(0, 1.28, columns), np.linspace(0, 1, rows), indexing="ij")
    x, y = x.ravel(), y.ravel()
    neutral = np.column_stack([x, y, 0.1 * np.sin(5 * x) * np.cos(4 * y)])
    ids = np.arange(columns * rows).reshape(columns, rows)
    corner, right, far, up = ids[:-1, :-1].ravel(), ids[1:, :-1].ravel(), ids[1:, 1:].ravel(), ids[:-1, 1:].ravel()
    faces = np.concatenate([np.column_stack([corner, right, far]), np.column_stack([corner, far, up])])
    examples = [neutral]
    for _ in range(expression_count):
        centre = rng.uniform([0.2, 0.2], [1.1, 0.8])
        falloff = np.exp(-((x - centre[0]) ** 2 + (y - centre[1]) ** 2) / rng.uniform(0.02, 0.1))
        angle = rng.uniform(-0.8, 0.8) * falloff
        displaced = neutral.copy()
        displaced[:, 0] = centre[0] + (x - centre[0]) * np.cos(angle) - neutral[:, 2] * np.sin(angle)
        displaced[:, 2] = (x - centre[0]) * np.sin(angle) + neutral[:, 2] * np.cos(angle)
        displaced += falloff[:, None] * rng.normal(0, 0.05, 3)
        examples.append(displaced)
    handles = rng.choice(len(neutral), handle_count, replace=False)
    return "synthetic", np.stack(examples), faces, handles


def ict_cases(data):
    """The ICT face area at 3,200 vertices and at full resolution (9,409 vertices)."""
    folder = data / "meshes" / "ict-facekit"
    neutral, faces = read_obj(folder / "generic_neutral_mesh.obj")
    faces = faces[(faces < ICT_FACE_VERTICES).all(axis=1)]
    vertices = [neutral[:ICT_FACE_VERTICES]]
    vertices += [read_obj(folder / "expressions" / f"{name}.obj")[0][:ICT_FACE_VERTICES] for name in ICT_EXPRESSIONS]
    examples = ExampleSet(names=("neutral", *ICT_EXPRESSIONS), vertices=np.stack(vertices), faces=faces, reference=0)
    landmarks = json.loads((folder / "vertex_indices.json").read_text())["idx_to_landmark_verts"]
    handles = np.array([landmarks[index] for index in ICT_LANDMARKS])
    simplified = simplify_examples(examples, 3200, keep=handles)
    return [("ict_3200", simplified.examples.vertices, simplified.examples.faces, simplified.remap(handles)),
            ("ict_full_face", examples.vertices, faces, handles)]


def animation_targets(examples, handles, frames=FRAMES, seed=1):
    """Handle targets of a smooth blendshape animation: (frames, h, 3)."""
    rng = np.random.default_rng(seed)
    steps = rng.normal(0, 0.04, (frames, len(examples) - 1))
    weights = np.clip(np.cumsum(steps, axis=0), -0.2, 1.0)
    changes = examples[1:, handles] - examples[0, handles]
    return examples[0, handles] + np.tensordot(weights, changes, axes=1)


CPU_FPS = {}  # the same runs' frames per CPU-second of this process, kept apart so the return value stays put


def time_frames(solver, targets, label=None):
    """Median-free throughput: frames per second over the whole run (after one warm-up frame).

    Frames per second of this process's CPU time are kept in ``CPU_FPS[label]`` too: on a shared machine
    (load above the core count) the wall-clock rate mostly measures the other jobs.
    """
    solver.reset()
    solver.solve(targets[0])
    iterations = []
    start, start_cpu = time.perf_counter(), time.process_time()
    for frame_targets in targets[1:]:
        solver.solve(frame_targets)
        iterations.append(solver.iterations)
    elapsed, elapsed_cpu = time.perf_counter() - start, time.process_time() - start_cpu
    if label is not None:
        CPU_FPS[label] = (len(targets) - 1) / elapsed_cpu
    return (len(targets) - 1) / elapsed, float(np.mean(iterations))


def benchmark_case(name, examples, faces, handles):
    targets = animation_targets(examples, handles)
    result = {"vertices": int(examples.shape[1]), "triangles": int(len(faces)), "examples": int(len(examples)),
              "handles": int(len(handles))}
    start = time.perf_counter()
    linear = MeshIK(examples, faces, handles, space="linear")
    linear.solve(targets[0])
    result["linear_setup_s"] = time.perf_counter() - start
    start = time.perf_counter()
    nonlinear = MeshIK(examples, faces, handles)
    result["nonlinear_setup_s"] = time.perf_counter() - start
    start = time.perf_counter()
    system = nonlinear._system("hard")
    result["factorization_s"] = time.perf_counter() - start
    del system
    nonlinear._systems.clear()
    CPU_FPS.clear()
    result["linear_fps"], _ = time_frames(linear, targets, "linear")
    result["linear_xy_fps"], _ = time_frames(linear, targets[..., :2], "linear_xy")
    result["nonlinear_fps"], result["nonlinear_iterations_per_frame"] = time_frames(nonlinear, targets, "nonlinear")
    result["nonlinear_xy_fps"], result["nonlinear_xy_iterations_per_frame"] = time_frames(
        nonlinear, targets[..., :2], "nonlinear_xy")
    # the drive path's settings: weights in [0, 1], firm soft handles, x,y targets
    bounded = MeshIK(examples, faces, handles, space="linear", weight_bounds=(0, 1), constraint_weight=1.0)
    result["linear_bounded_xy_fps"], _ = time_frames(bounded, targets[..., :2], "linear_bounded_xy")
    one_step = MeshIK(examples, faces, handles, max_iterations=1)
    result["nonlinear_one_iteration_fps"], _ = time_frames(one_step, targets, "nonlinear_one_iteration")
    result.update({f"{label}_cpu_fps": fps for label, fps in CPU_FPS.items()})
    result["load_average_1min"] = os.getloadavg()[0]
    return result


def main():
    cases = [synthetic_case()]
    data = Path(os.environ.get("TALKMESH_DATA", REPOSITORY.parent / "shared" / "data"))
    if (data / "meshes" / "ict-facekit").is_dir():
        cases += ict_cases(data)
    results = {}
    for name, examples, faces, handles in cases:
        results[name] = benchmark_case(name, examples, faces, handles)
        figures = results[name]
        print(f"{name:14s} {figures['vertices']:5d} v  factor {1e3 * figures['factorization_s']:6.1f} ms  "
              f"linear {figures['linear_fps']:7.0f} fps  nonlinear {figures['nonlinear_fps']:5.1f} fps "
              f"({figures['nonlinear_iterations_per_frame']:.1f} it/frame; x,y {figures['nonlinear_xy_fps']:.1f} fps)  "
              f"one iteration {figures['nonlinear_one_iteration_fps']:5.1f} fps  per CPU-second: linear "
              f"{figures['linear_cpu_fps']:.0f}, nonlinear {figures['nonlinear_cpu_fps']:.1f} "
              f"(x,y {figures['nonlinear_xy_cpu_fps']:.1f})  load {figures['load_average_1min']:.1f}", flush=True)
    with atomic_path(OUTPUT) as temporary:
        temporary.write_text(json.dumps(results, indent=2) + "\n")
    print(f"wrote {OUTPUT}")


if __name__ == "__main__":
    main()
