"""Snakemake adapter for the align_corpus and align_utterance rules."""
from pathlib import Path

from talkmesh.corpus.align import align
from talkmesh.corpus.digitize import label_frames, read_info
from talkmesh.io.textgrid import utterance_frame_count
from talkmesh.stages import job

with job(snakemake.log[0]):
    files = snakemake.input.transcript if "transcript" in snakemake.input.keys() else []
    files = [Path(files)] if isinstance(files, str) else [Path(path) for path in files]
    textgrid = next((path for path in files if path.suffix == ".TextGrid"), None)
    transcript = next((path for path in files if path.suffix != ".TextGrid"), None) or snakemake.params.get("text")
    alignment = align(snakemake.input.audio, transcript=transcript, textgrid=textgrid)
    if "info" in snakemake.input.keys():
        info = read_info(snakemake.input.info)
        fps, frame_count = info["fps"], info["frame_count"]
    else:  # an utterance: one label per frame of the meshes to come, the first at time 0
        fps = snakemake.params.fps
        frame_count = utterance_frame_count(alignment.duration_s, fps)
    label_frames(alignment, fps, frame_count, snakemake.output.textgrid, snakemake.output.labels)
