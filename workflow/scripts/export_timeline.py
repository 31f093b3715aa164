"""Snakemake adapter for the export_timeline rule."""
from talkmesh.export.timeline import write_timeline
from talkmesh.io.textgrid import read_textgrid
from talkmesh.stages import job

with job(snakemake.log[0]):
    write_timeline(snakemake.output.tsv, snakemake.output.json, read_textgrid(snakemake.input[0]))
