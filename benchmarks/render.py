"""Renderer speed: a textured, face-sized 6,000-vertex sphere at 640x480 under small head motion.

Renders ``frames`` frames at supersample 1 and 2, with all numba threads and with one, and times normals,
rasterization and shading per frame (wall and CPU time). Also measures the first-call (JIT) time with a cold
numba cache (in a subprocess) and with this process's cache. Writes results/benchmarks/render.json.

Run from the repository root: ``python -m benchmarks.render [--frames 100]`` or ``python -m benchmarks.run render``.
"""
import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numba
import numpy as np

from benchmarks.common import write_result
from talkmesh.core.geometry import vertex_normals
from talkmesh.core.render import Camera, rasterize, shade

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
        result = subprocess.run([sys.executable, "-m", "benchmarks.render", "--first-call-only"], check=True,
                                capture_output=True, text=True, cwd=Path(__file__).resolve().parents[1],
                                env={**os.environ, "NUMBA_CACHE_DIR": cache_dir,
                                     "PYTHONPATH": os.pathsep.join(sys.path)})
    return float(result.stdout.strip())


def time_frames(frame_count, supersample, threads):
    """Wall and CPU time per frame with the given number of numba threads."""
    camera = Camera.default(WIDTH, HEIGHT)
    vertices, faces, uv, textures, material_ids = scene()
    all_threads = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        render_frame(camera, vertices, faces, uv, textures, material_ids, 0, frame_count, supersample)  # warm up
        stages = []
        start, start_cpu = time.perf_counter(), time.process_time()
        for frame in range(frame_count):
            _, stage_s = render_frame(camera, vertices, faces, uv, textures, material_ids, frame, frame_count,
                                      supersample)
            stages.append(stage_s)
        total_s, total_cpu_s = time.perf_counter() - start, time.process_time() - start_cpu
    finally:
        numba.set_num_threads(all_threads)
    normals_ms, raster_ms, shade_ms = 1000 * np.mean(stages, axis=0)
    return {
        "supersample": supersample,
        "threads": threads,
        "frames": frame_count,
        "frames_per_s": round(frame_count / total_s, 1),
        "mean_frame_ms": round(1000 * total_s / frame_count, 1),
        "cpu_ms_per_frame": round(1000 * total_cpu_s / frame_count, 1),
        "normals_ms": round(normals_ms, 1),
        "rasterize_ms": round(raster_ms, 1),
        "shade_ms": round(shade_ms, 1),
    }


def main(frames=100):
    """Time the renderer and write results/benchmarks/render.json."""
    vertices, faces, _, _, _ = scene()
    rotation, translation = head_pose(0, 1)
    covered = rasterize(Camera.default(WIDTH, HEIGHT), vertices @ rotation.T + translation, faces).face_id >= 0
    figures = {
        "numba_threads": numba.get_num_threads(),
        "mesh": {"vertices": len(vertices), "triangles": len(faces), "image": [WIDTH, HEIGHT],
                 "image_fraction_covered": round(float(covered.mean()), 3)},
        "first_call_cold_cache_s": round(cold_compile_s(), 2),
        "first_call_warm_cache_s": round(first_call_s(), 2),
        # Single-thread CPU time per frame is the figure least disturbed by other jobs on a shared machine.
        "runs": [time_frames(frames, supersample, threads)
                 for supersample in (1, 2) for threads in (numba.get_num_threads(), 1)],
    }
    figures["numba_threading_layer"] = numba.threading_layer()
    figures["peak_memory_mb"] = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)
    return write_result("render", figures)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=100)
    parser.add_argument("--first-call-only", action="store_true", help=argparse.SUPPRESS)
    arguments = parser.parse_args()
    if arguments.first_call_only:
        print(first_call_s())
    else:
        main(arguments.frames)
