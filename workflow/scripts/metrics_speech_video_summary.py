"""Snakemake adapter for the metrics_speech_video_summary rule."""
import json

from talkmesh.core.progress import to_log
from talkmesh.io.records import write_json
from talkmesh.report.mouth_metrics import summarize

with to_log(snakemake.log[0]):
    write_json(snakemake.output[0], summarize([json.loads(open(path).read()) for path in snakemake.input]))
