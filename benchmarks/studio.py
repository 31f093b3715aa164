"""Benchmark: the demo studio's renderer on the real rig at 640x480, frames per second on this machine."""
import time

import numpy as np

from benchmarks.common import write_result
from talkmesh.studio import performance
from talkmesh.studio.film import Filming
from talkmesh.studio.rig import build_rig


def main(frames=90):
    started = time.perf_counter()
    rig = build_rig(0)
    rig_s = time.perf_counter() - started
    speech = performance.speak(["Bob bought a big brown map before the boat moved off."])
    figures = {"rig_build_s": round(rig_s, 2), "rig_vertices": len(rig.neutral), "rig_triangles": len(rig.faces)}
    for width, height in ((640, 480), (320, 240)):
        camera = performance.studio_camera(width, height)
        take = performance.perform(rig, speech, camera, seed=1)
        for supersample in (1, 2):
            filming = Filming(rig, take, camera, seed=0, supersample=supersample)
            filming.frame(0)  # compile and warm up
            count = min(frames, len(take["weights"]))
            started = time.perf_counter()
            for index in range(count):
                filming.frame(index)
            rate = count / (time.perf_counter() - started)
            figures[f"render_{width}x{height}_supersample{supersample}_frames_per_s"] = round(rate, 1)
    return write_result("studio", figures)


if __name__ == "__main__":
    main()
