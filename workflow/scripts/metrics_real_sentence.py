"""Snakemake adapter for the metrics_real_sentence rule."""
from talkmesh.stages import job
from talkmesh.stages.real_speaker import metrics_real_sentence

with job(snakemake.log[0]):
    metrics_real_sentence(dict(snakemake.input.items()), snakemake.params.speech_fps, snakemake.output[0])
