"""Snakemake adapter for the flow rule."""
from talkmesh.corpus.digitize import flow_chunk
from talkmesh.stages import job

with job(snakemake.log[0]):
    flow_chunk(snakemake.input.mouth, int(snakemake.wildcards.chunk), snakemake.params.chunks,
               snakemake.output[0], method=snakemake.params.method)
