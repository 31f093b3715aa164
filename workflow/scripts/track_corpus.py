"""Snakemake adapter for the track_corpus rule."""
from talkmesh.stages import job
from talkmesh.tracking.clips import track_corpus

with job(snakemake.log[0]):
    inputs = snakemake.input
    track_corpus(inputs.info, snakemake.output[0], inputs.points, inputs.head_motion,
                 corrections=snakemake.params.corrections)
