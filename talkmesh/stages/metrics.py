"""The work of the rules in ``workflow/rules/metrics.smk``: the demo's measures, read from and written to files."""
import json
from pathlib import Path

import numpy as np

from talkmesh.io.ply import read_ply
from talkmesh.io.records import write_json
from talkmesh.report import metrics


def metrics_animation(rig_folder, meshes_folder, truth_path, track_path, corpus_truth_path, kind, out_path):
    """Rule ``metrics_animation``: one held-out clip's meshes (and, for a drive video of its true render, its
    tracked points) against the truth, as :func:`talkmesh.report.metrics.animation_metrics` writes them to JSON.

    ``rig_folder`` holds ``neutral.ply`` and ``regions.json``; ``meshes_folder`` one PLY per frame; ``kind`` is
    ``"drive"`` or ``"speech"`` (a synthesized face's points are not in the true render's image).
    """
    rig = Path(rig_folder)
    regions = {name: np.array(ids) for name, ids in json.loads((rig / "regions.json").read_text()).items()}
    neutral, _ = read_ply(rig / "neutral.ply")
    meshes = np.stack([read_ply(path)[0] for path in sorted(Path(meshes_folder).glob("*.ply"))])
    points = None
    if kind == "drive":
        with np.load(track_path) as track:
            points = track["points"]
    with np.load(truth_path) as truth, np.load(corpus_truth_path) as corpus:
        figures = metrics.animation_metrics(meshes, truth, corpus, neutral, regions, points)
    write_json(out_path, figures)
    return figures


def metrics_summary(clip_paths, meshik_path, track_path=None):
    """Rules ``metrics_drive_summary`` and ``metrics_speech_summary``: frame-weighted means over the held-out
    clips' figures (:func:`talkmesh.report.metrics.summarize_clips`), the mesh measures to ``meshik_path`` and,
    with ``track_path``, the tracking measures there."""
    clips = [json.loads(Path(path).read_text()) for path in clip_paths]
    if track_path is not None:
        write_json(track_path, metrics.summarize_clips(clips, metrics.track_figure_names(clips[0])))
    write_json(meshik_path, metrics.summarize_clips(clips, metrics.mesh_figure_names(clips[0])))
