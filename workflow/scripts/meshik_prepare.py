"""Snakemake adapter for the meshik_prepare rule."""
from pathlib import Path

from talkmesh.core.progress import to_log
from talkmesh.meshik.animate import prepare_examples

with to_log(snakemake.log[0]):
    examples = snakemake.input.examples
    feature_vertices = snakemake.input.get("feature_vertices") or Path(examples) / "feature_vertices.json"
    prepare_examples(examples, feature_vertices, snakemake.output[0], reference=snakemake.params.reference,
                     simplify_to=snakemake.params.simplify_to)
