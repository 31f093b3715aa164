"""Snakemake adapter for the figure_benchmarks rule."""
from talkmesh.report.figures import plot_benchmarks
from talkmesh.stages import job

with job(snakemake.log[0]) as log:
    totals = plot_benchmarks(snakemake.params.folder, snakemake.output[0])
    log.info(f"{len(totals)} rules, {sum(seconds for _, seconds in totals.values()):.1f} s of jobs in all")
