"""Snakemake adapter for the figure_mmm rule."""
from talkmesh.figures import plot_mmm
from talkmesh.progress import to_log

with to_log(snakemake.log[0]):
    plot_mmm(snakemake.input[0], snakemake.output.prototypes, snakemake.output.spectra)
