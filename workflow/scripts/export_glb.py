"""Snakemake adapter for the export_glb rule."""
from talkmesh.export import animation_fps, export_glb
from talkmesh.io.records import write_json
from talkmesh.progress import to_log

with to_log(snakemake.log[0]):
    inputs, output = snakemake.input, snakemake.output
    fps = animation_fps(snakemake.params.fps, inputs.get("track"))
    write_json(output.fit, export_glb(output.glb, inputs.meshes, inputs.examples, fps, weights_path=output.weights))
