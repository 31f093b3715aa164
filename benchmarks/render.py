"""Renderer speed: a textured, face-sized 6,000-vertex sphere at 640x480 under small head motion.

Renders ``--frames`` frames at supersample 1 and 2, times normals, rasterization and shading per frame, measures
the first-call (JIT) time both with a cold numba cache (in a subprocess) and with this process's cache, and
writes everything with machine information to ``--output``.

Usage, from the repository root with talkmesh importable (installed, or ``PYTHONPATH=.``):
``python benchmarks/render.py [--frames 100] [--output results/benchmarks/render.json]``
"""
import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numba
import numpy as np

from talkmesh.render import Camera, rasterize, shade, vertex_normals

WIDTH, HEIGHT = 640, 480


def face_sized_sphere(rows=60, cols=100, radius_m=0.08):
    """UV sphere about the size of a face: vertices (6000, 3) around the origin, faces (11800, 3), uv (6000, 2)."""
    polar, azimuth = np.meshgrid(np.linspace(0, np.pi, rows), np.linspace(0, 2 * np.pi, cols, endpoint=False),
                                 indexing="ij")
    vertices = np.stack([np.sin(polar) * np.cos(azimuth), -np.cos(polar), np.sin(polar) * np.sin(azimuth)], -1)
    uv = np.stack([azimuth / (2 * np.pi), polar / np.pi], -1).reshape(-1, 2)
    ring = np.arange(cols)
    faces = []
    for row in range(rows - 1):
        a, b = row * cols + ring, row * cols + (ring + 1) % cols
        faces += [np.stack([a, a + cols, b], 1), np.stack([b, a + cols, b + cols], 1)]
    return vertices.reshape(-1, 3) * radius_m, np.concatenate(faces).astype(np.int32), uv


def head_pose(frame, frame_count):
    """Rotation (3, 3) and translation (3,) of a small smooth head motion: +-6 degrees yaw, +-1 cm sway."""
    phase = 2 * np.pi * frame / frame_count
    yaw, pitch = np.radians(6) * np.sin(phase), np.radians(3) * np.sin(2 * phase)
    rotation_yaw = np.array([[np.cos(yaw), 0, np.sin(yaw)], [0, 1, 0], [-np.sin(yaw), 0, np.cos(yaw)]])
    rotation_pitch = np.array([[1, 0, 0], [0, np.cos(pitch), -np.sin(pitch)], [0, np.sin(pitch), np.cos(pitch)]])
    return rotation_pitch @ rotation_yaw, np.array([0.01 * np.sin(phase), 0.005 * np.cos(phase), 0.6])


def scene():
    rng = np.random.default_rng(0)
    vertices, faces, uv = face_sized_sphere()
    textures = [rng.random((1024, 1024, 3), dtype=np.float32), rng.random((256, 256, 3), dtype=np.float32)]
    material_ids = (np.arange(len(faces)) // 400 % 2).astype(np.int32)
    return vertices, faces, uv, textures, material_ids


def render_frame(camera, model_vertices, faces, uv, textures, material_ids, frame, frame_count, supersample):
    """Render one frame; returns the image and the seconds spent on normals, rasterization and shading."""
    rotation, translation = head_pose(frame, frame_count)
    vertices = model_vertices @ rotation.T + translation
    start = time.perf_counter()
    normals = vertex_normals(vertices, faces)
    normals_done = time.perf_counter()
    gbuffer = rasterize(camera, vertices, faces, supersample=supersample)
    raster_done = time.perf_counter()
    image = shade(gbuffer, vertices, faces, uv, normals, material_ids, textures, background=(0.2, 0.2, 0.2))
    shade_done = time.perf_counter()
    return image, (normals_done - start, raster_done - normals_done, shade_done - raster_done)


def first_call_s():
    """Seconds for the first render of this process (JIT compile, or load from the numba cache)."""
    camera = Camera.default(WIDTH, HEIGHT)
    vertices, faces, uv, textures, material_ids = scene()
    start = time.perf_counter()
    render_frame(camera, vertices, faces, uv, textures, material_ids, 0, 1, 1)
    return time.perf_counter() - start


def cold_compile_s():
    """First-call seconds in a fresh interpreter with an empty numba cache."""
    with tempfile.TemporaryDirectory() as cache_dir:
        result = subprocess.run([sys.executable, __file__, "--first-call-only"], check=True, capture_output=True,
                                text=True, env={**os.environ, "NUMBA_CACHE_DIR": cache_dir,
                                                "PYTHONPATH": os.pathsep.join(sys.path)})
    return float(result.stdout.strip())


def time_frames(frame_count, supersample):
    camera = Camera.default(WIDTH, HEIGHT)
    vertices, faces, uv, textures, material_ids = scene()
    render_frame(camera, vertices, faces, uv, textures, material_ids, 0, frame_count, supersample)  # warm up
    stages = []
    start = time.perf_counter()
    for frame in range(frame_count):
        _, stage_s = render_frame(camera, vertices, faces, uv, textures, material_ids, frame, frame_count,
                                  supersample)
        stages.append(stage_s)
    total_s = time.perf_counter() - start
    normals_ms, raster_ms, shade_ms = 1000 * np.mean(stages, axis=0)
    return {
        "supersample": supersample,
        "frames": frame_count,
        "frames_per_s": frame_count / total_s,
        "mean_frame_ms": 1000 * total_s / frame_count,
        "normals_ms": normals_ms,
        "rasterize_ms": raster_ms,
        "shade_ms": shade_ms,
    }


def machine_info():
    with open("/proc/meminfo") as meminfo:
        total_kb = int(next(line for line in meminfo if line.startswith("MemTotal")).split()[1])
    cpu_model = platform.processor()
    with open("/proc/cpuinfo") as cpuinfo:
        cpu_model = next((line.split(":", 1)[1].strip() for line in cpuinfo if line.startswith("model name")),
                         cpu_model)
    return {
        "cpu": cpu_model,
        "cores": len(os.sched_getaffinity(0)),
        "memory_gb": round(total_kb / 2 ** 20, 1),
        "load_average_1min_at_start": os.getloadavg()[0],  # other jobs on the machine slow the figures down
        "python": platform.python_version(),
        "numpy": np.__version__,
        "numba": numba.__version__,
        "numba_threads": numba.get_num_threads(),
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=100)
    parser.add_argument("--output", type=Path, default=Path("results/benchmarks/render.json"))
    parser.add_argument("--first-call-only", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.first_call_only:
        print(first_call_s())
        return
    machine = machine_info()
    vertices, faces, _, _, _ = scene()
    rotation, translation = head_pose(0, 1)
    covered = rasterize(Camera.default(WIDTH, HEIGHT), vertices @ rotation.T + translation, faces).face_id >= 0
    report = {
        "machine": machine,
        "mesh": {"vertices": len(vertices), "triangles": len(faces), "image": [WIDTH, HEIGHT],
                 "image_fraction_covered": float(covered.mean())},
        "first_call_cold_cache_s": cold_compile_s(),
        "first_call_warm_cache_s": first_call_s(),
        "runs": [time_frames(args.frames, supersample) for supersample in (1, 2)],
    }
    report["machine"]["numba_threading_layer"] = numba.threading_layer()
    report["peak_memory_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(report, indent=2) + "\n")
    for run in report["runs"]:
        print(f"supersample {run['supersample']}: {run['frames_per_s']:.1f} frames/s "
              f"(normals {run['normals_ms']:.1f} ms, rasterize {run['rasterize_ms']:.1f} ms, "
              f"shade {run['shade_ms']:.1f} ms per frame)")
    print(f"first call: {report['first_call_cold_cache_s']:.1f} s cold cache, "
          f"{report['first_call_warm_cache_s']:.1f} s warm cache; written to {args.output}")


if __name__ == "__main__":
    main()
