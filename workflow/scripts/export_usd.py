"""Snakemake adapter for the export_usd rule."""
from talkmesh.export.timeline import animation_fps
from talkmesh.io.ply import read_ply
from talkmesh.io.usd import list_mesh_frames, write_usd
from talkmesh.stages import job

with job(snakemake.log[0]):
    inputs = snakemake.input
    _, faces = read_ply(list_mesh_frames(inputs.meshes)[0])
    write_usd(snakemake.output[0], inputs.meshes, faces, animation_fps(snakemake.params.fps, inputs.get("track")),
              audio_path=inputs.get("audio"))
