"""The preview a person judges in seconds: the face video and its tracked points beside the shaded mesh."""


rule preview:
    """preview.mp4: the face video with the 48 tracked points, the mesh shaded from the front and at three
    quarters, with the audio (H.264 + AAC)."""
    input:
        unpack(preview_inputs),
    output:
        "results/{kind}/{name}/preview.mp4",
    params:
        code=library_code("preview.py"),
        height=config["preview"]["height"],
        supersample=config["preview"]["supersample"],
        three_quarter_deg=config["preview"]["three_quarter_deg"],
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/preview/{kind}_{name}.log",
    benchmark:
        "results/benchmarks/preview/{kind}_{name}.tsv"
    threads: 1
    resources:
        mem_mb=1500,
    script:
        "../scripts/preview.py"
