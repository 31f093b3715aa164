"""Snakemake adapter for the synthesize_mouth rule."""
from talkmesh.progress import to_log
from talkmesh.speech import synthesize_mouth

with to_log(snakemake.log[0]):
    inputs = snakemake.input
    synthesize_mouth(inputs.morphable, inputs.model, inputs.labels, snakemake.params.fps, snakemake.output[0])
