"""Snakemake adapter for the report_metrics rule."""
from talkmesh.figures import write_metrics_table
from talkmesh.progress import to_log

with to_log(snakemake.log[0]):
    write_metrics_table(list(snakemake.input), snakemake.output[0])
