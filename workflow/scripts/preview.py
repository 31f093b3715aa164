"""Snakemake adapter for the preview rule."""
from talkmesh.report.preview import write_preview
from talkmesh.stages import job

with job(snakemake.log[0]):
    inputs, params = snakemake.input, snakemake.params
    write_preview(inputs.video, inputs.track, inputs.meshes, snakemake.output[0], audio_path=inputs.get("audio"),
                  height=params.height, supersample=params.supersample, three_quarter_deg=params.three_quarter_deg)
