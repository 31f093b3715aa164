"""Snakemake adapter for the synthesize_mouth and synthesize_mouth_viseme_lookup rules."""
from talkmesh.core.progress import to_log
from talkmesh.mmm.synthesis import synthesize_mouth

with to_log(snakemake.log[0]):
    inputs = snakemake.input
    synthesize_mouth(inputs.morphable, inputs.model, inputs.labels, snakemake.params.fps, snakemake.output.mouth,
                     parameters_path=snakemake.output.parameters, method=snakemake.params.method)
