"""Snakemake adapter for the demo_record_corpus and demo_record_held_out rules."""
from talkmesh.core.progress import to_log
from talkmesh.studio import demo
from talkmesh.studio.performance import studio_camera
from talkmesh.studio.rig import load_rig

with to_log(snakemake.log[0]) as log:
    params, output = snakemake.params, snakemake.output
    rig = load_rig(snakemake.input.rig)
    camera = studio_camera(*params.size)
    if "held_out" in snakemake.wildcards.keys():
        number = int(snakemake.wildcards.held_out.removeprefix("heldout"))
        sentences = [demo.held_out_sentence(number, params.held_out)]
        seed, points = params.seed * 1000 + number, None
    else:
        sentences = demo.corpus_sentences(params.seconds, params.held_out)
        seed, points = params.seed, output.points
    result = demo.record(rig, sentences, camera, seed, output.truth, output.audio, output.transcript, points)
    log.info(f"{len(sentences)} sentences, {len(result['weights'])} frames, {float(result['duration_s']):.2f} s")
