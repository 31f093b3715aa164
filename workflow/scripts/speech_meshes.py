"""Snakemake adapter for the speech_meshes rule."""
from talkmesh.io.records import read_npz, write_npz
from talkmesh.io.textgrid import read_frame_labels, read_frame_rate
from talkmesh.meshik.speech import read_speech_model, speech_weights, write_blended_meshes
from talkmesh.stages import job

with job(snakemake.log[0]):
    inputs = snakemake.input
    prepared = read_npz(inputs.examples, "prepare the example meshes again")  # as meshik.animate.load_prepared
    model = read_speech_model(read_npz(inputs.model, "retrain the speech model"), inputs.model)
    corpus = read_npz(inputs.corpus_weights, "solve the corpus animation again",
                      keys=("weights",))
    labels = read_frame_labels(inputs.labels)
    weights = speech_weights(prepared, model, labels, corpus["weights"], read_frame_labels(inputs.corpus_labels),
                             where=inputs.model, fps=read_frame_rate(inputs.labels), audio_path=inputs.audio)
    write_blended_meshes(prepared, weights, snakemake.output.meshes)
    write_npz(snakemake.output.weights, {"weights": weights})
