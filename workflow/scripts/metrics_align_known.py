"""Snakemake adapter for the metrics_align_known rule."""
from talkmesh.io.records import write_json
from talkmesh.report.corpus_metrics import known_alignment_metrics
from talkmesh.stages import job

with job(snakemake.log[0]):
    write_json(snakemake.output[0], known_alignment_metrics(snakemake.input.textgrid, snakemake.input.info))
