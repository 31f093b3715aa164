"""Snakemake adapter for the meshik_prepare rule."""
from pathlib import Path

from talkmesh.meshik.animate import prepare_examples
from talkmesh.stages import job

with job(snakemake.log[0]):
    examples = snakemake.input.examples
    feature_vertices = snakemake.input.get("feature_vertices") or Path(examples) / "feature_vertices.json"
    prepare_examples(examples, feature_vertices, snakemake.output[0], reference=snakemake.params.reference,
                     simplify_to=snakemake.params.simplify_to)
