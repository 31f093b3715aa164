"""Snakemake adapter for the demo_rig rule."""
from talkmesh.core.progress import to_log
from talkmesh.studio.demo import write_rig
from talkmesh.studio.real_rig import make_rig

with to_log(snakemake.log[0]):
    rig = make_rig(snakemake.params.seed, snakemake.params.rig)
    write_rig(rig, snakemake.output.folder)
    rig.save(snakemake.output.cache)
