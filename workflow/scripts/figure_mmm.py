"""Snakemake adapter for the figure_mmm rule."""
from talkmesh.core.progress import to_log
from talkmesh.report.figures import plot_mmm

with to_log(snakemake.log[0]):
    plot_mmm(snakemake.input[0], snakemake.output.prototypes, snakemake.output.spectra)
