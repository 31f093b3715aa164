"""Snakemake adapter for the digitize rule."""
from talkmesh.corpus.takes import digitize_takes
from talkmesh.stages import job

with job(snakemake.log[0]):
    output = snakemake.output
    digitize_takes(snakemake.params.takes, output.frames, output.info, output.audio, snakemake.params.size)
