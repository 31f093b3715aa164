"""Snakemake adapter for the metrics summary rules: frame-weighted means over the demo's held-out sentences."""
import json

import numpy as np

from talkmesh.core.progress import to_log
from talkmesh.io.records import write_json

with to_log(snakemake.log[0]):
    each = [json.loads(open(path).read()) for path in snakemake.input]
    frames = np.array([figures["frames"] for figures in each], dtype=float)

    def summary(keys):
        figures = {**{key: float(np.average([f[key] for f in each], weights=frames)) for key in keys},
                   "frames": int(frames.sum())}
        if "lip_vertex_error_over_better_baseline" in figures:  # a ratio of the means, not a mean of ratios
            figures["lip_vertex_error_over_better_baseline"] = figures["lip_vertex_error_percent"] / min(
                figures["neutral_baseline_lip_vertex_error_percent"],
                figures["mean_viseme_baseline_lip_vertex_error_percent"])
        return figures

    mesh_keys = [key for key in each[0] if "vertex_error" in key]
    if "track" in snakemake.output.keys():
        track_keys = [key for key in each[0] if "point" in key or "lip_error" in key or "drift" in key]
        write_json(snakemake.output.track, summary(track_keys))
        write_json(snakemake.output.meshik, summary(mesh_keys))
    else:
        write_json(snakemake.output[0], summary(mesh_keys))
