"""Snakemake adapter for the demo_corpus_video and demo_held_out_video rules."""
import tempfile
from pathlib import Path

from talkmesh.io.video import concatenate, mux_audio
from talkmesh.stages import job

with job(snakemake.log[0]), tempfile.TemporaryDirectory(dir=Path(snakemake.output[0]).parent) as scratch:
    picture = Path(scratch) / "picture.mp4"
    concatenate(snakemake.input.chunks, picture)
    mux_audio(picture, snakemake.input.audio, snakemake.output[0])
