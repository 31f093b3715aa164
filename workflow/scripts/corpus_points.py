"""Snakemake adapter for the corpus_points rule."""
from talkmesh.stages import job
from talkmesh.tracking.landmarks import write_first_frame_points

with job(snakemake.log[0]):
    write_first_frame_points(snakemake.input.video, snakemake.output[0])
