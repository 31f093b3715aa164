"""Snakemake adapter for the digitize rule."""
from talkmesh.corpus.digitize import digitize
from talkmesh.stages import job

with job(snakemake.log[0]):
    output = snakemake.output
    digitize(snakemake.input[0], output.frames, output.info, output.audio, snakemake.params.size)
