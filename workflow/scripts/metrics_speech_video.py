"""Snakemake adapter for the metrics_speech_video rule."""
from talkmesh.io.records import write_json
from talkmesh.report.mouth_metrics import measure_closure_thresholds, measure_utterance
from talkmesh.stages import job

with job(snakemake.log[0]):
    inputs = snakemake.input
    thresholds = measure_closure_thresholds(inputs.morphable, inputs.analysis, inputs.labels, inputs.info,
                                            inputs.points, inputs.motion, inputs.corpus_truth)
    figures = measure_utterance(inputs.truth, inputs.render, inputs.stabilized, inputs.motion, inputs.info,
                                inputs.points, inputs.morphable,
                                {"trajectory": (inputs.mouth, inputs.parameters),
                                 "viseme_lookup": (inputs.baseline_mouth, inputs.baseline_parameters)},
                                face_path=inputs.face, closure_thresholds=thresholds)
    write_json(snakemake.output[0], figures)
