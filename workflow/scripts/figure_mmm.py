"""Snakemake adapter for the figure_mmm rule."""
from talkmesh.report.figures import plot_mmm
from talkmesh.stages import job

with job(snakemake.log[0]):
    plot_mmm(snakemake.input[0], snakemake.output.prototypes, snakemake.output.spectra)
