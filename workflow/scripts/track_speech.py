"""Snakemake adapter for the track_speech rule."""
from talkmesh.mmm.paste import pasted_frames
from talkmesh.stages import job
from talkmesh.tracking.clips import track_synthesized

with job(snakemake.log[0]):
    inputs = snakemake.input
    # the pasted frames as face.mp4 shows them, before its H.264 compression
    frames = pasted_frames(inputs.mouth, inputs.stabilized, inputs.motion, inputs.labels)
    track_synthesized(frames, snakemake.output[0], inputs.points, inputs.info, fps=snakemake.params.fps)
