"""Snakemake adapter for the figure_speech rule."""
from talkmesh.core.progress import to_log
from talkmesh.report.figures import plot_alignment, plot_trajectory

with to_log(snakemake.log[0]):
    inputs, output = snakemake.input, snakemake.output
    plot_alignment(inputs.audio, inputs.textgrid, output.alignment)
    plot_trajectory(inputs.model, inputs.labels, output.trajectory, parameters_path=inputs.parameters)
