"""Snakemake adapter for the paste_face rule."""
from talkmesh.mmm.paste import paste_face
from talkmesh.stages import job

with job(snakemake.log[0]):
    inputs = snakemake.input
    paste_face(inputs.mouth, inputs.stabilized, inputs.motion, inputs.labels, inputs.audio, snakemake.params.fps,
               snakemake.output[0])
