"""Snakemake adapter for the metrics_animation rule."""
import json
from pathlib import Path

import numpy as np

from talkmesh.core.progress import to_log
from talkmesh.io.ply import read_ply
from talkmesh.io.records import write_json
from talkmesh.report import metrics

with to_log(snakemake.log[0]):
    rig = Path(snakemake.input.rig)
    regions = {name: np.array(ids) for name, ids in json.loads((rig / "regions.json").read_text()).items()}
    neutral, _ = read_ply(rig / "neutral.ply")
    meshes = np.stack([read_ply(path)[0] for path in sorted(Path(snakemake.input.meshes).glob("*.ply"))])
    with np.load(snakemake.input.truth) as truth, np.load(snakemake.input.track) as track:
        frames = min(len(meshes), len(truth["vertices"]))  # speech meshes follow the alignment's length
        true_meshes = truth["vertices"][:frames].astype(np.float64)
        phones = truth["frame_phone"][:frames]
        figures = {}
        if snakemake.wildcards.kind == "drive":  # a drive video's points are in the true render's image
            figures = metrics.track_metrics(track["points"], truth["points"])
    with np.load(snakemake.input.corpus_truth) as corpus:
        viseme_meshes = metrics.mean_viseme_meshes(corpus["vertices"], corpus["frame_phone"], phones)
    figures.update(metrics.mesh_metrics(meshes[:frames], true_meshes, neutral, regions, viseme_meshes))
    write_json(snakemake.output[0], figures)
