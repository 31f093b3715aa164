"""Snakemake adapter for the metrics_corpus rule."""
import numpy as np

from talkmesh.corpus.digitize import read_flows
from talkmesh.io.records import write_json
from talkmesh.io.textgrid import read_textgrid
from talkmesh.report import metrics
from talkmesh.stages import job

with job(snakemake.log[0]) as log:
    with np.load(snakemake.input.truth) as data:
        truth = {key: data[key] for key in data.files if key != "vertices"}
    with np.load(snakemake.input.motion) as motion:
        write_json(snakemake.output.stabilize, metrics.stabilize_metrics(motion, truth))
    write_json(snakemake.output.align, metrics.align_metrics(read_textgrid(snakemake.input.textgrid), truth))
    write_json(snakemake.output.flow, metrics.flow_metrics(snakemake.input.mouth, read_flows(snakemake.input.flows)))
    log.info("metrics written")
