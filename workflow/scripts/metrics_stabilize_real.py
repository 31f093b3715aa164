"""Snakemake adapter for the metrics_stabilize_real rule."""
from talkmesh.io.records import write_json
from talkmesh.report.corpus_metrics import stabilize_jitter_metrics
from talkmesh.stages import job

with job(snakemake.log[0]):
    inputs = snakemake.input
    write_json(snakemake.output[0], stabilize_jitter_metrics(inputs.frames, inputs.stabilized, inputs.motion,
                                                             inputs.info))
