"""Snakemake adapter for the metrics summary rules: frame-weighted means over the demo's held-out sentences."""
from talkmesh.stages import job
from talkmesh.stages.metrics import metrics_summary

with job(snakemake.log[0]):
    output = snakemake.output
    if "track" in output.keys():
        metrics_summary(list(snakemake.input), output.meshik, track_path=output.track)
    else:
        metrics_summary(list(snakemake.input), output[0])
