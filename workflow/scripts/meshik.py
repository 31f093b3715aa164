"""Snakemake adapter for the meshik and meshik_corpus rules."""
from talkmesh.stages import job
from talkmesh.stages.animate import meshik

with job(snakemake.log[0]):
    params = snakemake.params
    meshik(snakemake.input.examples, snakemake.input.track, snakemake.output.get("meshes"), snakemake.output.weights,
           params.settings, params.field_of_view_deg, params.moving_head)
