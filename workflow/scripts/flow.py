"""Snakemake adapter for the flow rule."""
from talkmesh.core.progress import to_log
from talkmesh.corpus.digitize import flow_chunk

with to_log(snakemake.log[0]):
    flow_chunk(snakemake.input.mouth, int(snakemake.wildcards.chunk), snakemake.params.chunks,
               snakemake.output[0], method=snakemake.params.method)
