"""Snakemake adapter for the export_glb rule."""
from talkmesh.export.blendshapes import export_glb, export_glb_weights
from talkmesh.export.timeline import animation_fps
from talkmesh.io.records import read_npz, write_json
from talkmesh.stages import job

with job(snakemake.log[0]):
    inputs, output = snakemake.input, snakemake.output
    fps = animation_fps(snakemake.params.fps, inputs.get("track"))
    if "example_weights" in inputs.keys():  # the meshes are the examples' blend by these weights: no fit
        weights = read_npz(inputs.example_weights, "make the speech meshes again", keys=("weights",))["weights"]
        figures = export_glb_weights(output.glb, inputs.examples, weights, fps, weights_path=output.weights,
                                     where=inputs.example_weights)
    else:
        figures = export_glb(output.glb, inputs.meshes, inputs.examples, fps, weights_path=output.weights)
    write_json(output.fit, figures)
