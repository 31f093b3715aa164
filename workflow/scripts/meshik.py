"""Snakemake adapter for the meshik_drive rule."""
import numpy as np

from talkmesh.animate import animate, load_prepared
from talkmesh.io.records import write_npz
from talkmesh.progress import to_log

with to_log(snakemake.log[0]):
    params = snakemake.params
    with np.load(snakemake.input.track) as track:
        points = track["stabilized_points"]
    weights = animate(load_prepared(snakemake.input.examples), points, snakemake.output.meshes, space=params.space,
                      constraint_weight=params.constraint_weight, depth=params.depth, smoothing=params.smoothing,
                      where=snakemake.input.track)
    write_npz(snakemake.output.weights, {"weights": weights})
