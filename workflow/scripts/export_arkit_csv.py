"""Snakemake adapter for the export_arkit_csv rule."""
import numpy as np

from talkmesh.export import write_arkit_csv
from talkmesh.progress import to_log

with to_log(snakemake.log[0]):
    with np.load(snakemake.input[0]) as fitted:
        write_arkit_csv(snakemake.output[0], fitted["weights"], [str(n) for n in fitted["names"]], float(fitted["fps"]))
