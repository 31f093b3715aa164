"""Snakemake adapter for the export_glb rule."""
from talkmesh.export.blendshapes import export_glb
from talkmesh.export.timeline import animation_fps
from talkmesh.io.records import write_json
from talkmesh.stages import job

with job(snakemake.log[0]):
    inputs, output = snakemake.input, snakemake.output
    fps = animation_fps(snakemake.params.fps, inputs.get("track"))
    write_json(output.fit, export_glb(output.glb, inputs.meshes, inputs.examples, fps, weights_path=output.weights))
