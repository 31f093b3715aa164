"""Snakemake adapter for the corpus_points rule."""
from talkmesh.core.progress import to_log
from talkmesh.tracking.landmarks import write_first_frame_points

with to_log(snakemake.log[0]):
    write_first_frame_points(snakemake.input.video, snakemake.output[0])
