"""talkmesh: speech-driven 3D facial animation as a cached, incremental, parallel workflow.

`snakemake --cores 2` builds the embedded demo studio and runs every stage on it.
"""


from pathlib import Path


configfile: Path(workflow.basedir) / "config.yaml"


report: "workflow/report/workflow.rst"


include: "workflow/rules/common.smk"
include: "workflow/rules/demo.smk"
include: "workflow/rules/corpus.smk"
include: "workflow/rules/mmm.smk"
include: "workflow/rules/animate.smk"
include: "workflow/rules/export.smk"
include: "workflow/rules/blender.smk"
include: "workflow/rules/preview.smk"
include: "workflow/rules/metrics.smk"
include: "workflow/rules/report.smk"


rule all:
    """Everything: the demo studio and, on it, every stage of the workflow."""
    input:
        final_targets,
    default_target: True
