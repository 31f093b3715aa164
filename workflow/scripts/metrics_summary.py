"""Snakemake adapter for the metrics_drive_summary rule: frame-weighted means over the held-out renders."""
import json

import numpy as np

from talkmesh.io.records import write_json
from talkmesh.progress import to_log

with to_log(snakemake.log[0]):
    each = [json.loads(open(path).read()) for path in snakemake.input]
    frames = np.array([figures["frames"] for figures in each], dtype=float)

    def mean(key):
        return float(np.average([figures[key] for figures in each], weights=frames))

    track_keys = [key for key in each[0] if "point" in key or "lip_error" in key or "drift" in key]
    mesh_keys = [key for key in each[0] if "vertex_error" in key]
    write_json(snakemake.output.track, {**{key: mean(key) for key in track_keys}, "frames": int(frames.sum())})
    write_json(snakemake.output.meshik, {**{key: mean(key) for key in mesh_keys}, "frames": int(frames.sum())})
