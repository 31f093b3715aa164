"""Snakemake adapter for the demo_record_corpus and demo_record_held_out rules."""
from talkmesh.stages import job
from talkmesh.stages.demo import demo_record

with job(snakemake.log[0]) as log:
    params, output = snakemake.params, snakemake.output
    sentences, result = demo_record(snakemake.input.rig, params.size, params.seed, params.held_out, output.truth,
                                    output.audio, output.transcript, seconds=params.get("seconds"),
                                    held_out=snakemake.wildcards.get("held_out"), points_path=output.get("points"))
    log.info(f"{len(sentences)} sentences, {len(result['weights'])} frames, {float(result['duration_s']):.2f} s")
