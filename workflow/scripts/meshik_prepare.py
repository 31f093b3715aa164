"""Snakemake adapter for the meshik_prepare rule."""
from talkmesh.meshik.animate import prepare_examples
from talkmesh.stages import job

with job(snakemake.log[0]):
    examples = snakemake.input.examples
    # a named input given a list of files comes as a list; a folder or a glob as one string
    examples = examples if isinstance(examples, str) else list(examples)
    prepare_examples(examples, snakemake.input.get("feature_vertices"), snakemake.output[0],
                     reference=snakemake.params.reference, simplify_to=snakemake.params.simplify_to)
