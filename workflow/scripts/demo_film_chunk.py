"""Snakemake adapter for the demo_film_chunk rule."""
import numba

from talkmesh.core.progress import Progress
from talkmesh.io.video import VideoWriter
from talkmesh.stages import job
from talkmesh.studio import demo
from talkmesh.studio.film import Filming
from talkmesh.studio.performance import FPS, studio_camera
from talkmesh.studio.rig import load_rig

with job(snakemake.log[0]):
    numba.set_num_threads(snakemake.threads)  # parallel chunks share the cores: no oversubscription
    params = snakemake.params
    performance = demo.load_performance(snakemake.input.truth)
    start, stop = demo.chunk_range(len(performance["weights"]), int(snakemake.wildcards.chunk), params.chunks)
    camera = studio_camera(*params.size)
    filming = Filming(load_rig(snakemake.input.rig), performance, camera, params.seed, params.supersample)
    progress = Progress(f"film {snakemake.wildcards.recording} frames {start}-{stop}", stop - start)
    with VideoWriter(snakemake.output[0], FPS, camera.size) as writer:
        for frame in filming.frames(start, stop):
            writer.write(frame)
            progress.update()
    progress.close()
