"""Snakemake adapter for the metrics_real_closure_thresholds rule."""
from talkmesh.stages import job
from talkmesh.stages.real_speaker import metrics_real_closure_thresholds

with job(snakemake.log[0]):
    metrics_real_closure_thresholds(snakemake.input.stabilized, snakemake.input.labels, snakemake.input.motion,
                                    snakemake.output[0])
