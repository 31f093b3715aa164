"""Snakemake adapter for the speech_train rule."""
from talkmesh.core.settings import TrajectorySettings
from talkmesh.io.records import write_json
from talkmesh.mmm.synthesis import train_weights
from talkmesh.stages import job

with job(snakemake.log[0]):
    settings = TrajectorySettings(**snakemake.params.trajectory)
    figures = train_weights(snakemake.input.weights, snakemake.input.labels, snakemake.output.model,
                            settings=settings, examples_path=snakemake.input.examples, audio_path=snakemake.input.audio,
                            track_path=snakemake.input.track)
    write_json(snakemake.output.metrics, figures)
