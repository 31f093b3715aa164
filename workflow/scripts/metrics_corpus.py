"""Snakemake adapter for the metrics_corpus rule."""
import numpy as np

from talkmesh import metrics
from talkmesh.corpus import read_flows
from talkmesh.io.textgrid import read_textgrid
from talkmesh.progress import to_log
from talkmesh.io.records import write_json

with to_log(snakemake.log[0]) as log:
    with np.load(snakemake.input.truth) as data:
        truth = {key: data[key] for key in data.files if key != "vertices"}
    with np.load(snakemake.input.motion) as motion:
        write_json(snakemake.output.stabilize, metrics.stabilize_metrics(motion, truth))
    write_json(snakemake.output.align, metrics.align_metrics(read_textgrid(snakemake.input.textgrid), truth))
    write_json(snakemake.output.flow, metrics.flow_metrics(snakemake.input.mouth, read_flows(snakemake.input.flows)))
    log.info("metrics written")
