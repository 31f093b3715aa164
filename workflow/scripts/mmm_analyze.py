"""Snakemake adapter for the mmm_analyze rule."""
from talkmesh.mmm.synthesis import analyze_chunk
from talkmesh.stages import job

with job(snakemake.log[0]):
    inputs, params = snakemake.input, snakemake.params
    analyze_chunk(inputs.model, inputs.mouth, inputs.flows, int(snakemake.wildcards.chunk), params.chunks,
                  snakemake.output[0], prior=params.prior)
