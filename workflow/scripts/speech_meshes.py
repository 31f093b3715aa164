"""Snakemake adapter for the speech_meshes rule."""
from talkmesh.core.progress import to_log
from talkmesh.corpus.digitize import read_frame_labels
from talkmesh.io.records import read_npz, write_npz
from talkmesh.meshik.animate import load_prepared, upper_face_examples, write_blended_meshes
from talkmesh.mmm.synthesis import synthesize_weights, with_background_upper_face

with to_log(snakemake.log[0]):
    inputs = snakemake.input
    prepared = load_prepared(inputs.examples)
    weights = synthesize_weights(inputs.model, inputs.labels, len(prepared["vertices"]))
    corpus = read_npz(inputs.corpus_weights, "rerun the corpus animation: snakemake --forcerun meshik_corpus",
                      keys=("weights",))
    weights = with_background_upper_face(weights, upper_face_examples(prepared), corpus["weights"],
                                         read_frame_labels(inputs.corpus_labels))
    write_blended_meshes(prepared, weights, snakemake.output.meshes)
    write_npz(snakemake.output.weights, {"weights": weights})
