"""Snakemake adapter for the track_speech rule."""
from talkmesh.animate import track_synthesized
from talkmesh.progress import to_log

with to_log(snakemake.log[0]):
    inputs = snakemake.input
    track_synthesized(inputs.video, snakemake.output[0], inputs.points, inputs.info)
