"""Snakemake adapter for the mmm_train rule."""
from talkmesh.core.settings import TrajectorySettings
from talkmesh.io.records import write_json
from talkmesh.mmm.synthesis import train
from talkmesh.stages import job

with job(snakemake.log[0]):
    figures = train(snakemake.input.analysis, snakemake.input.labels, snakemake.output.model,
                    settings=TrajectorySettings(**snakemake.params.trajectory), audio_path=snakemake.input.audio,
                    track_path=snakemake.input.track)
    write_json(snakemake.output.metrics, figures)
