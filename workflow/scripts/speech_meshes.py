"""Snakemake adapter for the speech_meshes rule."""
from talkmesh.corpus.digitize import read_frame_labels
from talkmesh.io.records import read_npz, write_npz
from talkmesh.meshik.animate import load_prepared, upper_face_examples, write_blended_meshes
from talkmesh.mmm.synthesis import synthesize_weights, with_background_upper_face
from talkmesh.stages import job

with job(snakemake.log[0]):
    inputs = snakemake.input
    prepared = load_prepared(inputs.examples)
    weights = synthesize_weights(inputs.model, inputs.labels, len(prepared["vertices"]))
    corpus = read_npz(inputs.corpus_weights, "solve the corpus animation again",
                      keys=("weights",))
    weights = with_background_upper_face(weights, upper_face_examples(prepared), corpus["weights"],
                                         read_frame_labels(inputs.corpus_labels))
    write_blended_meshes(prepared, weights, snakemake.output.meshes)
    write_npz(snakemake.output.weights, {"weights": weights})
