"""Snakemake adapter for the metrics_real_speaker rule."""
from talkmesh.stages import job
from talkmesh.stages.real_speaker import metrics_real_speaker

with job(snakemake.log[0]):
    metrics_real_speaker(list(snakemake.input.sentences), snakemake.input.closure_thresholds, snakemake.output[0])
