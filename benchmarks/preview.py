"""Preview rendering speed: frames per second of preview.mp4 (decode, draw points, two shaded mesh views, encode).

The case is the demo rig (seed 0, about 4,000 vertices) animated for 150 frames at 29.97 fps beside a 320x240
face video, panels 240 pixels high (the workflow's default), with anti-aliasing 2 (the default) and 1, on one
core. The mesh renders alone (two views) are timed as well, and the other stages' frames per second recorded by
their own benchmarks in results/benchmarks/*.json are listed beside it, to tell whether the preview is the
slowest stage.

Run: python -m benchmarks.run preview  ->  prints the figures and writes results/benchmarks/preview.json
"""
import os

for variable in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(variable, "1")  # one core, before numpy loads BLAS

import json  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from benchmarks.common import RESULTS, write_result  # noqa: E402

FRAMES = 150
FPS = 30000 / 1001


def make_clip(folder, frames=FRAMES, seed=0):
    """A 320x240 video with moving texture, its 48 points, the demo rig's meshes and an audio track."""
    from benchmarks.export import make_animation
    from talkmesh.io.audio import write_wav
    from talkmesh.io.records import write_npz
    from talkmesh.io.video import VideoWriter

    rng = np.random.default_rng(seed)
    video = folder / "face.mp4"
    base = rng.integers(0, 255, (240, 320, 3), dtype=np.uint8)
    with VideoWriter(video, FPS, (320, 240)) as writer:
        for frame in range(frames):
            writer.write(np.roll(base, frame, axis=1))
    points = 160 + 60 * rng.uniform(-1, 1, (frames, 48, 2)) * [1, 1.4]
    write_npz(folder / "track.npz", {"points": points, "fps": np.float64(FPS)})
    make_animation(folder / "meshes", frames=frames, seed=seed)
    write_wav(folder / "audio.wav", 0.1 * rng.normal(size=int(16000 * frames / FPS)), 16000)
    return video, folder / "track.npz", folder / "meshes", folder / "audio.wav"


def other_stages():
    """Frames per second the other stages' benchmarks recorded (results/benchmarks/*.json), where present."""
    found = {}
    wanted = {"studio": ["render_320x240_supersample1_frames_per_s"], "track": ["frames_per_s"],
              "stabilize_flow": ["stabilize_fps", "flow_fps"],
              "mmm": ["analysis_fps_one_process", "synthesis_fps_1_thread"]}
    for name, keys in wanted.items():
        path = RESULTS / f"{name}.json"
        if path.is_file():
            figures = json.loads(path.read_text())
            found.update({f"{name}.{key}": figures[key] for key in keys if key in figures})
    meshik = RESULTS / "meshik.json"
    if meshik.is_file():
        figures = json.loads(meshik.read_text()).get("synthetic", {})
        found.update({f"meshik.synthetic.{key}": figures[key] for key in ("linear_fps", "nonlinear_xy_fps")
                      if key in figures})
    return found


def main():
    from talkmesh.io.ply import read_ply
    from talkmesh.report.preview import MeshViews, write_preview

    with tempfile.TemporaryDirectory(prefix="talkmesh-preview-") as work:
        work = Path(work)
        video, track, meshes, audio = make_clip(work)
        vertices, faces = read_ply(meshes / "000000.ply")
        figures = {"frames": FRAMES, "video": "320x240", "panel_height": 240, "vertices": len(vertices),
                   "triangles": len(faces)}
        for supersample in (2, 1):
            views = MeshViews(vertices, faces, (240, 240), supersample=supersample)
            views.render(vertices)  # compile
            start = time.perf_counter()
            for _ in range(30):
                views.render(vertices)
            figures[f"mesh_views_supersample{supersample}_frames_per_s"] = round(30 / (time.perf_counter() - start), 1)
            write_preview(video, track, meshes, work / "warm.mp4", audio_path=audio, supersample=supersample)
            start, cpu = time.perf_counter(), time.process_time()
            write_preview(video, track, meshes, work / "preview.mp4", audio_path=audio, supersample=supersample)
            wall, cpu = time.perf_counter() - start, time.process_time() - cpu
            figures[f"preview_supersample{supersample}_frames_per_s"] = round(FRAMES / wall, 1)
            # CPU of this process only: decoding and encoding run in ffmpeg processes of their own
            figures[f"preview_supersample{supersample}_process_cpu_frames_per_s"] = round(FRAMES / cpu, 1)
    stages = other_stages()
    figures["other_stages_frames_per_s"] = stages
    if stages:
        slowest = min(stages, key=stages.get)
        figures["slowest_other_stage"] = slowest
        figures["preview_is_slowest"] = figures["preview_supersample2_frames_per_s"] < stages[slowest]
    return write_result("preview", figures)


if __name__ == "__main__":
    main()
