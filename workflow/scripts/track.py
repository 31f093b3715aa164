"""Snakemake adapter for the track_drive and track_corpus rules."""
from talkmesh.core.progress import to_log
from talkmesh.tracking.clips import track_video

with to_log(snakemake.log[0]):
    inputs = snakemake.input
    track_video(inputs.video, snakemake.output[0], points_path=inputs.get("points"),
                reference_video=inputs.get("reference_video"), reference_points_path=inputs.get("reference_points"),
                corrections=snakemake.params.corrections, head_motion_path=inputs.get("head_motion"))
