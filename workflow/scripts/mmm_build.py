"""Snakemake adapter for the mmm_build rule."""
from talkmesh.mmm.synthesis import build
from talkmesh.stages import job

with job(snakemake.log[0]):
    inputs = snakemake.input
    build(inputs.mouth, inputs.flows, inputs.labels, inputs.motion, snakemake.output[0],
          n_prototypes=snakemake.params.prototypes)
