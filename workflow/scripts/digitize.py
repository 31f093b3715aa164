"""Snakemake adapter for the digitize rule."""
from talkmesh.core.progress import to_log
from talkmesh.corpus.digitize import digitize

with to_log(snakemake.log[0]):
    output = snakemake.output
    digitize(snakemake.input[0], output.frames, output.info, output.audio, snakemake.params.size)
