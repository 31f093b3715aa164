"""Snakemake adapter for the figure_clip rule."""
from talkmesh.report.figures import plot_mesh_stills, plot_tracking
from talkmesh.stages import job

with job(snakemake.log[0]):
    inputs, output = snakemake.input, snakemake.output
    plot_tracking(inputs.video, inputs.track, output.tracking)
    plot_mesh_stills(inputs.meshes, output.meshes)
