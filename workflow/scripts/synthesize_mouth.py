"""Snakemake adapter for the synthesize_mouth and synthesize_mouth_viseme_lookup rules."""
from talkmesh.mmm.synthesis import synthesize_mouth
from talkmesh.stages import job

with job(snakemake.log[0]):
    inputs = snakemake.input
    synthesize_mouth(inputs.morphable, inputs.model, inputs.labels, snakemake.params.fps, snakemake.output.mouth,
                     parameters_path=snakemake.output.parameters, method=snakemake.params.method,
                     audio_path=inputs.get("audio"), articulation=snakemake.params.get("articulation", 1.0))
