"""Snakemake adapter for the stabilize rule."""
from talkmesh.corpus.digitize import stabilize_corpus
from talkmesh.stages import job

with job(snakemake.log[0]):
    params, output = snakemake.params, snakemake.output
    stabilize_corpus(snakemake.input.frames, snakemake.input.info, output.motion, output.stabilized, output.mouth,
                     mask=params.mask, method=params.method, robust=params.robust,
                     max_iterations=params.max_iterations)
