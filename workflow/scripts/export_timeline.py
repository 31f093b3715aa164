"""Snakemake adapter for the export_timeline rule."""
from talkmesh.export import write_timeline
from talkmesh.io.textgrid import read_textgrid
from talkmesh.progress import to_log

with to_log(snakemake.log[0]):
    write_timeline(snakemake.output.tsv, snakemake.output.json, read_textgrid(snakemake.input[0]))
