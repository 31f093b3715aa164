"""Snakemake adapter for the report_metrics rule."""
from talkmesh.report.figures import write_metrics_table
from talkmesh.stages import job

with job(snakemake.log[0]):
    write_metrics_table(list(snakemake.input), snakemake.output[0])
