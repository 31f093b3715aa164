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


rule track_speech:
    """Track the 48 points through an utterance's synthesized face (face.mp4's frames before H.264, enlarged to the
    corpus video's size), starting from the user's clicks."""
    input:
        mouth="results/speech/{name}/mouth.mkv",
        stabilized="results/corpus/stabilized.mkv",
        motion="results/corpus/head_motion.npz",
        labels="results/corpus/frame_phones.tsv",
        points=CORPUS_POINTS,
        info="results/corpus/info.json",
    output:
        "results/speech/{name}/track.npz",
    params:
        fps=SPEECH_FPS,
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/track_speech/{name}.log",
    benchmark:
        "results/benchmarks/track_speech/{name}.tsv"
    threads: 1
    resources:
        mem_mb=1500,
    script:
        "../scripts/track_speech.py"


rule meshik:
    """One mesh per frame of a drive video or a synthesized utterance, by MeshIK over the example meshes."""
    input:
        examples="results/meshik/examples.npz",
        track="results/{kind}/{name}/track.npz",
    output:
        meshes=directory("results/{kind}/{name}/meshes"),
        weights="results/{kind}/{name}/weights.npz",
    params:
        settings=lambda wildcards: meshik_settings(config, wildcards.kind),
        field_of_view_deg=config["tracking"]["field_of_view_deg"],
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/meshik/{kind}_{name}.log",
    benchmark:
        "results/benchmarks/meshik/{kind}_{name}.tsv"
    threads: 1
    resources:
        mem_mb=2000,
    script:
        "../scripts/meshik.py"
