"""Snakemake adapter for the flow rule."""
from talkmesh.corpus import flow_chunk
from talkmesh.progress import to_log

with to_log(snakemake.log[0]):
    flow_chunk(snakemake.input.mouth, int(snakemake.wildcards.chunk), snakemake.params.chunks,
               snakemake.output[0], method=snakemake.params.method)
