"""Frames per second of stabilization and mouth flow at 320x240, and accuracy against speed of each flow method.

Run from the repository root: ``python benchmarks/stabilize_flow.py``. Uses the GRID clips under
``TALKMESH_DATA`` (default ``../shared/data``) when present, else a synthetic textured sequence. Prints the
figures and writes ``results/benchmarks/stabilize_flow.json``.

Figures:

- ``stabilize_fps``: `estimate_head_motion` plus `stabilize_frame`, one video stream.
- ``flow_fps``: `flow_to_reference` from the stabilized reference's lower face to each stabilized frame's.
- ``pipeline_fps``: both, one stream; ``pipeline_fps_2_streams``: two videos at once in two threads (what
  ``--cores 2`` does with two chunk jobs), total frames per second.
- ``flow_methods``: per method, ms per 320x240 frame and mean endpoint error on a known smooth warp.
"""
import json
import os
import platform
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from talkmesh.corpus import face_regions, flow, stabilize  # noqa: E402
from talkmesh.io.atomic import atomic_path  # noqa: E402
from talkmesh.studio.textures import noise_texture

SIZE = stabilize.ANALYSIS_SIZE
ROOT = Path(__file__).resolve().parents[1]


def textured_image(seed, size=SIZE):
    """Multi-octave blurred noise, (h, w) uint8."""
    return noise_texture(seed, size, octaves=6, blur_px=1.2, grey_range=(25, 225))



def load_videos():
    """Lists of 320x240 BGR frames, and where they came from."""
    data = Path(os.environ.get("TALKMESH_DATA", ROOT.parent / "shared" / "data"))
    clips = sorted((data / "video" / "grid").glob("*.mpg"))
    videos = []
    for path in clips:
        capture = cv2.VideoCapture(str(path))
        frames = []
        while True:
            ok, frame = capture.read()
            if not ok:
                break
            frames.append(cv2.resize(frame, SIZE, interpolation=cv2.INTER_AREA))
        videos.append(frames)
    if videos:
        return videos, f"GRID clips ({len(videos)}) in {data / 'video' / 'grid'}"
    texture = textured_image(0)
    frames = []
    for index in range(75):
        shift = np.array([[1, 0, 3 * np.sin(index / 10)], [0, 1, 2 * np.cos(index / 13)], [0, 0, 1.0]])
        frames.append(cv2.cvtColor(cv2.warpPerspective(texture, shift, SIZE, borderMode=cv2.BORDER_REFLECT),
                                   cv2.COLOR_GRAY2BGR))
    return [frames, frames], "synthetic textured sequence"


def head_region(frames):
    """Head mask, and the mouth box of the reference (Haar face when found, else the lower middle)."""
    face = face_regions.detect_face(frames[0])
    if face is None:
        face = np.array([80, 40, 240, 200])
    return face_regions.head_mask(frames[0], override=face.tolist()), face_regions.mouth_box(face, SIZE)


def run_video(frames, mask, box):
    """Time stabilization and mouth flow over one video; returns (stabilize_s, flow_s)."""
    start = time.perf_counter()
    motion = stabilize.estimate_head_motion(iter(frames), mask)
    stills = [stabilize.stabilize_frame(frame, homography) for frame, homography in zip(frames, motion.homographies)]
    stabilized = time.perf_counter()
    reference = face_regions.crop_box(flow.to_gray_u8(stills[0]), box)
    for still in stills:
        flow.flow_to_reference(reference, face_regions.crop_box(flow.to_gray_u8(still), box))
    return stabilized - start, time.perf_counter() - stabilized


def flow_method_table():
    frame = textured_image(1)
    height, width = frame.shape
    y, x = np.mgrid[0:height, 0:width].astype(np.float32)
    angle = np.deg2rad(2.0)
    true = np.stack([2.5 + 0.02 * (x - width / 2) - angle * (y - height / 2) + np.sin(y / 20),
                     -1.5 + angle * (x - width / 2) + 0.02 * (y - height / 2) + np.cos(x / 25)], -1)
    true = true.astype(np.float32)
    reference = cv2.remap(frame, x + true[..., 0], y + true[..., 1], cv2.INTER_CUBIC,
                          borderMode=cv2.BORDER_REFLECT)
    inner = (slice(16, -16), slice(16, -16))
    table = {}
    for method in flow.METHODS:
        flow.flow_to_reference(reference, frame, method)  # create the engine outside the timing
        repeats = 3 if method == "deepflow" else 20
        start = time.perf_counter()
        for _ in range(repeats):
            estimated = flow.flow_to_reference(reference, frame, method)
        elapsed_ms = (time.perf_counter() - start) / repeats * 1000
        error = float(np.linalg.norm(estimated - true, axis=-1)[inner].mean())
        table[method] = {"ms_per_frame": round(elapsed_ms, 2), "endpoint_error_px": round(error, 4)}
    return table


def main():
    videos, source = load_videos()
    regions = [head_region(frames) for frames in videos]
    total_frames = sum(len(frames) for frames in videos)
    run_video(videos[0][:5], *regions[0])  # warm up OpenCV's thread pool and flow objects
    stabilize_s = flow_s = 0.0
    for frames, (mask, box) in zip(videos, regions):
        seconds = run_video(frames, mask, box)
        stabilize_s += seconds[0]
        flow_s += seconds[1]
    pairs = [(videos[i], *regions[i]) for i in range(len(videos))]
    start = time.perf_counter()
    with ThreadPoolExecutor(2) as pool:
        list(pool.map(lambda job: run_video(*job), pairs))
    parallel_s = time.perf_counter() - start
    results = {
        "source": source,
        "frames": total_frames,
        "analysis_size": list(SIZE),
        "stabilize_fps": round(total_frames / stabilize_s, 1),
        "flow_fps": round(total_frames / flow_s, 1),
        "pipeline_fps": round(total_frames / (stabilize_s + flow_s), 1),
        "pipeline_fps_2_streams": round(total_frames / parallel_s, 1),
        "flow_methods": flow_method_table(),
        "machine": {"platform": platform.platform(), "processor": platform.processor() or platform.machine(),
                    "cpu_count": os.cpu_count(), "opencv_threads": cv2.getNumThreads(),
                    "python": platform.python_version(), "numpy": np.__version__, "opencv": cv2.__version__,
                    "load_average": list(os.getloadavg())},
    }
    print(json.dumps(results, indent=2))
    output = ROOT / "results" / "benchmarks" / "stabilize_flow.json"
    with atomic_path(output) as temporary:
        temporary.write_text(json.dumps(results, indent=2) + "\n")
    print(f"wrote {output}")


if __name__ == "__main__":
    main()
