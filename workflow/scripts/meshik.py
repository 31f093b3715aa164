"""Snakemake adapter for the meshik rule."""
import numpy as np

from talkmesh.animate import animate, load_prepared
from talkmesh.io.records import write_npz
from talkmesh.progress import to_log

with to_log(snakemake.log[0]):
    params = snakemake.params
    # a drive video's head moves: its pose is removed with the mesh's shape; a synthesized face's head is still
    moving_head = snakemake.wildcards.kind == "drive"
    with np.load(snakemake.input.track) as track:
        points = track["points"] if moving_head else track["stabilized_points"]
    weights = animate(load_prepared(snakemake.input.examples), points, snakemake.output.meshes, space=params.space,
                      constraint_weight=params.constraint_weight, depth=params.depth, smoothing=params.smoothing,
                      head_pose=moving_head, neutral_frame=None if moving_head else 0, where=snakemake.input.track)
    write_npz(snakemake.output.weights, {"weights": weights})
