"""Export speed per frame: USD (crate and text), glb with its blendshape fit, ARKit CSV, on one core.

The case is the demo rig (seed 0, about 4,000 vertices, ARKit-named expressions) animated for 100 frames at
29.97 fps by a smooth random walk of its weights, plus a small smooth non-blendshape deformation so the fit
has a residual as on MeshIK output. Frames are written as PLY first; every export reads them from the folder,
as the workflow does. Validator runs (USD's UsdValidation, the Khronos glTF-Validator) are timed once, and, when
Blender's Python is installed (tools/blender), the .blend and FBX Blender makes of the .glb.

Run: python -m benchmarks.run export  ->  prints the figures and writes results/benchmarks/export.json
"""
import os

for variable in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(variable, "1")  # one core, before numpy loads BLAS

import tempfile  # noqa: E402
import time  # noqa: E402
from fractions import Fraction  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from benchmarks.common import write_result  # noqa: E402

FRAMES = 100
FPS = Fraction(30000, 1001)


def make_animation(folder, frames=FRAMES, seed=0):
    """Write ``frames`` PLY meshes of the demo rig; return the rig's neutral, offsets, names and faces."""
    from talkmesh.io.ply import write_ply
    from talkmesh.studio.rig import build_rig

    rig = build_rig(seed)
    names = sorted(rig.shapes)
    offsets = np.stack([rig.shapes[name] for name in names])
    rng = np.random.default_rng(seed)
    steps = rng.normal(scale=0.08, size=(frames, len(names)))
    weights = np.clip(np.cumsum(steps, axis=0) + rng.uniform(0, 0.3, len(names)), 0, 1)
    wobble = np.sin(rig.neutral[:, [1, 2, 0]] * 0.7)
    for frame in range(frames):
        vertices = rig.neutral + np.tensordot(weights[frame], offsets, axes=1)
        vertices += 0.02 * np.sin(0.2 * frame) * wobble
        write_ply(folder / f"{frame:06d}.ply", vertices, rig.faces)
    return rig.neutral, offsets, names, np.asarray(rig.faces, dtype=np.int64)


def timed(function, *args, **kwargs):
    start = time.perf_counter()
    result = function(*args, **kwargs)
    return result, time.perf_counter() - start


def main():
    from talkmesh.export.arkit import write_arkit_csv
    from talkmesh.export.blender import build_blend, find_blender_python
    from talkmesh.export.blendshapes import fit_blend_weights, summarize_fit_error
    from talkmesh.io.audio import write_wav
    from talkmesh.io.gltf import find_validator, validate_glb, write_glb
    from talkmesh.io.usd import validate_usd, write_usd

    with tempfile.TemporaryDirectory(prefix="talkmesh-export-") as work:
        work = Path(work)
        meshes = work / "meshes"
        neutral, offsets, names, faces = make_animation(meshes)
        audio = work / "audio.wav"
        write_wav(audio, np.zeros(int(16000 * FRAMES / float(FPS))), 16000)

        _, usdc_s = timed(write_usd, work / "face.usdc", meshes, faces, FPS, audio_path=audio)
        _, usda_s = timed(write_usd, work / "face.usda", meshes, faces, FPS, audio_path=audio)
        (weights, fit_error), fit_s = timed(fit_blend_weights, meshes, neutral, offsets)
        _, glb_write_s = timed(write_glb, work / "face.glb", neutral, faces, offsets, names, weights, float(FPS))
        _, csv_s = timed(write_arkit_csv, work / "face.csv", weights, names, float(FPS))
        usd_issues, usd_validate_s = timed(validate_usd, work / "face.usdc")
        figures = {
            "frames": FRAMES, "vertices": len(neutral), "triangles": len(faces), "blendshapes": len(names),
            "usdc_ms_per_frame": round(1000 * usdc_s / FRAMES, 2),
            "usda_ms_per_frame": round(1000 * usda_s / FRAMES, 2),
            "glb_ms_per_frame": round(1000 * (fit_s + glb_write_s) / FRAMES, 2),
            "glb_fit_ms_per_frame": round(1000 * fit_s / FRAMES, 2),
            "glb_write_ms_per_frame": round(1000 * glb_write_s / FRAMES, 2),
            "csv_ms_per_frame": round(1000 * csv_s / FRAMES, 3),
            **{f"glb_{key}_cm": round(value, 5) for key, value in summarize_fit_error(fit_error).items()},
            "usdc_mb": round((work / "face.usdc").stat().st_size / 2 ** 20, 2),
            "usda_mb": round((work / "face.usda").stat().st_size / 2 ** 20, 2),
            "glb_mb": round((work / "face.glb").stat().st_size / 2 ** 20, 2),
            "usd_validate_s": round(usd_validate_s, 2),
            "usd_validation_errors": sum(issue[0] == "Error" for issue in usd_issues),
        }
        if find_validator() is not None:
            report, glb_validate_s = timed(validate_glb, work / "face.glb")
            figures.update(glb_validate_s=round(glb_validate_s, 2), glb_validation_errors=report["numErrors"],
                           glb_validation_warnings=report["numWarnings"])
        if find_blender_python() is not None:  # Blender's start (a few seconds) is part of each figure
            _, blend_s = timed(build_blend, work / "face.glb", float(FPS), blend_path=work / "face.blend",
                               audio_path=audio)
            _, fbx_s = timed(build_blend, work / "face.glb", float(FPS), fbx_path=work / "face.fbx")
            figures.update(blend_s=round(blend_s, 2), blend_ms_per_frame=round(1000 * blend_s / FRAMES, 2),
                           fbx_s=round(fbx_s, 2), fbx_ms_per_frame=round(1000 * fbx_s / FRAMES, 2),
                           blend_mb=round((work / "face.blend").stat().st_size / 2 ** 20, 2),
                           fbx_mb=round((work / "face.fbx").stat().st_size / 2 ** 20, 2))
    return write_result("export", figures)


if __name__ == "__main__":
    main()
