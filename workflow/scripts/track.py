"""Snakemake adapter for the track_drive rule."""
from talkmesh.stages import job
from talkmesh.tracking.clips import track_video

with job(snakemake.log[0]):
    inputs = snakemake.input
    track_video(inputs.video, snakemake.output[0], points_path=inputs.get("points"),
                reference_video=inputs.get("reference_video"), reference_points_path=inputs.get("reference_points"),
                corrections=snakemake.params.corrections, head_motion_path=inputs.get("head_motion"))
