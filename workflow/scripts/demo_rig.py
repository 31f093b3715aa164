"""Snakemake adapter for the demo_rig rule."""
from talkmesh.stages import job
from talkmesh.studio.demo import write_rig
from talkmesh.studio.real_rig import make_rig

with job(snakemake.log[0]):
    rig = make_rig(snakemake.params.seed, snakemake.params.rig)
    write_rig(rig, snakemake.output.folder)
    rig.save(snakemake.output.cache)
