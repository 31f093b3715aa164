"""Snakemake adapter for the export_arkit_csv rule."""
import numpy as np

from talkmesh.export.arkit import write_arkit_csv, write_live_link_csv
from talkmesh.stages import job

with job(snakemake.log[0]) as log:
    with np.load(snakemake.input[0]) as fitted:
        weights, names, fps = fitted["weights"], [str(name) for name in fitted["names"]], float(fitted["fps"])
    columns = write_arkit_csv(snakemake.output.arkit, weights, names, fps)
    driven = write_live_link_csv(snakemake.output.live_link, weights, names, fps)
    log.info(f"{columns} ARKit-named examples of {len(names)}; {driven} of Live Link Face's 52 shapes driven")
