"""Snakemake adapter for the metrics_speech_video_summary rule."""
import json

from talkmesh.io.records import write_json
from talkmesh.report.mouth_metrics import summarize
from talkmesh.stages import job

with job(snakemake.log[0]):
    write_json(snakemake.output[0], summarize([json.loads(open(path).read()) for path in snakemake.input]))
