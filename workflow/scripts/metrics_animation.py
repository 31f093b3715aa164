"""Snakemake adapter for the metrics_animation rule."""
from talkmesh.stages import job
from talkmesh.stages.metrics import metrics_animation

with job(snakemake.log[0]):
    inputs = snakemake.input
    metrics_animation(inputs.rig, inputs.meshes, inputs.truth, inputs.track, inputs.corpus_truth,
                      snakemake.wildcards.kind, snakemake.output[0])
