"""Snakemake adapter for the metrics_align_known rule."""
from talkmesh.corpus.speaker_align import read_speaker_model
from talkmesh.io.records import write_json
from talkmesh.report.corpus_metrics import known_alignment_metrics
from talkmesh.stages import job

with job(snakemake.log[0]):
    metrics = known_alignment_metrics(snakemake.input.textgrid, snakemake.input.info)
    for path in snakemake.input.speaker:  # the speaker aligner, checked on takes it was not trained on
        metrics |= read_speaker_model(path).validation_metrics()
    write_json(snakemake.output[0], metrics)
