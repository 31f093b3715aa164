"""Snakemake adapter for the report_metrics rule."""
from talkmesh.core.progress import to_log
from talkmesh.report.figures import write_metrics_table

with to_log(snakemake.log[0]):
    write_metrics_table(list(snakemake.input), snakemake.output[0])
