"""Snakemake adapter for the figure_speech rule."""
from talkmesh.report.figures import plot_alignment, plot_trajectory
from talkmesh.stages import job

with job(snakemake.log[0]):
    inputs, output = snakemake.input, snakemake.output
    plot_alignment(inputs.audio, inputs.textgrid, output.alignment)
    plot_trajectory(inputs.model, inputs.labels, output.trajectory, parameters_path=inputs.parameters)
