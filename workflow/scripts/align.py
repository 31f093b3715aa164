"""Snakemake adapter for the align_utterance rule (the corpus's is align_corpus)."""
from pathlib import Path

from talkmesh.corpus.align import align
from talkmesh.io.textgrid import label_frames, utterance_frame_count
from talkmesh.stages import job

with job(snakemake.log[0]):
    files = snakemake.input.transcript if "transcript" in snakemake.input.keys() else []
    files = [Path(files)] if isinstance(files, str) else [Path(path) for path in files]
    textgrid = next((path for path in files if path.suffix == ".TextGrid"), None)
    transcript = next((path for path in files if path.suffix != ".TextGrid"), None) or snakemake.params.get("text")
    alignment = align(snakemake.input.audio, transcript=transcript, textgrid=textgrid)
    fps = snakemake.params.fps  # one label per frame of the meshes to come, the first at time 0
    label_frames(alignment, fps, utterance_frame_count(alignment.duration_s, fps), snakemake.output.textgrid,
                 snakemake.output.labels)
