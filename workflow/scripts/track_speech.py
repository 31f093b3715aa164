"""Snakemake adapter for the track_speech rule."""
from talkmesh.animate import track_synthesized
from talkmesh.progress import to_log
from talkmesh.speech import pasted_frames

with to_log(snakemake.log[0]):
    inputs = snakemake.input
    # the pasted frames as face.mp4 shows them, before its H.264 compression
    frames = pasted_frames(inputs.mouth, inputs.stabilized, inputs.motion, inputs.labels)
    track_synthesized(frames, snakemake.output[0], inputs.points, inputs.info, fps=snakemake.params.fps)
