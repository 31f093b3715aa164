"""Tracking and MeshIK: from a face video to one 3D mesh per frame."""


rule meshik_prepare:
    """Load and check the example meshes, optionally decimate them to one shared connectivity."""
    input:
        unpack(example_inputs),
    output:
        "results/meshik/examples.npz",
    params:
        reference=config["meshes"]["reference"],
        simplify_to=config["meshes"]["simplify_to"],
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/meshik_prepare.log",
    benchmark:
        "results/benchmarks/meshik_prepare.tsv"
    threads: 1
    resources:
        mem_mb=2000,
    script:
        "../scripts/meshik_prepare.py"


rule track_drive:
    """Track the 48 feature points through a drive video, head motion removed."""
    input:
        unpack(drive_points),
        video=drive_video,
    output:
        "results/drive/{name}/track.npz",
    params:
        corrections=drive_corrections,
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/track_drive/{name}.log",
    benchmark:
        "results/benchmarks/track_drive/{name}.tsv"
    threads: 1
    resources:
        mem_mb=1500,
    script:
        "../scripts/track.py"


rule meshik_drive:
    """One mesh per frame of a drive video, by MeshIK over the example meshes."""
    input:
        examples="results/meshik/examples.npz",
        track="results/drive/{name}/track.npz",
    output:
        meshes=directory("results/drive/{name}/meshes"),
        weights="results/drive/{name}/weights.npz",
    params:
        space=config["meshik"]["space"],
        constraint_weight=config["meshik"]["constraint_weight"],
        depth=config["meshik"]["depth"],
        smoothing=config["meshik"]["smoothing"],
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/meshik_drive/{name}.log",
    benchmark:
        "results/benchmarks/meshik_drive/{name}.tsv"
    threads: 1
    resources:
        mem_mb=2000,
    script:
        "../scripts/meshik.py"
