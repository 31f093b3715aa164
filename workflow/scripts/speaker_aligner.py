"""Snakemake adapter for the speaker_aligner rule."""
from talkmesh.stages.speaker_aligner import train_speaker_aligner
from talkmesh.stages import job

with job(snakemake.log[0]):
    train_speaker_aligner(snakemake.input.audio, snakemake.params.takes, snakemake.input.info,
                          snakemake.input.textgrid, snakemake.output[0])
