"""Snakemake adapter for the export_blend and export_fbx rules."""
from talkmesh.export.blender import build_blend
from talkmesh.export.timeline import animation_fps
from talkmesh.stages import job

with job(snakemake.log[0]) as log:
    inputs, params = snakemake.input, snakemake.params
    path = {f"{params.format}_path": snakemake.output[0]}
    audio = inputs.get("audio") if params.format == "blend" else None  # FBX carries no sound
    result = build_blend(inputs.glb, animation_fps(params.fps, inputs.get("track")), audio_path=audio,
                         python=params.python, **path)
    log.info(f"Blender {result['blender']}: {result['frames']} frames, {result['shape_keys']} shape keys, "
             f"{result['scene_rate']:.3f} fps")
