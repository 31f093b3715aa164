"""Snakemake adapter for the align_corpus rule."""
from talkmesh.corpus.takes import align_takes
from talkmesh.stages import job

with job(snakemake.log[0]):
    align_takes(snakemake.input.audio, snakemake.params.takes, snakemake.input.info, snakemake.output.textgrid,
                snakemake.output.labels)
