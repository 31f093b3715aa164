"""Snakemake adapter for the demo_rig rule."""
from talkmesh.progress import to_log
from talkmesh.studio.demo import write_rig
from talkmesh.studio.rig import build_rig

with to_log(snakemake.log[0]):
    write_rig(build_rig(snakemake.params.seed), snakemake.output[0])
