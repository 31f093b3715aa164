"""Snakemake adapter for the export_timeline rule."""
from talkmesh.core.progress import to_log
from talkmesh.export.timeline import write_timeline
from talkmesh.io.textgrid import read_textgrid

with to_log(snakemake.log[0]):
    write_timeline(snakemake.output.tsv, snakemake.output.json, read_textgrid(snakemake.input[0]))
