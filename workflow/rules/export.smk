"""Deliverables animation tools open: USD, glTF with morph targets, ARKit curves, the phoneme timeline."""


rule export_usd:
    """The meshes as one USD mesh with time-sampled points at the video frame rate (and the speech audio)."""
    input:
        unpack(export_inputs),
    output:
        "results/{kind}/{name}/animation.usdc",
    params:
        code=library_code("export_usd.py"),
        fps=export_fps,
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/export_usd/{kind}_{name}.log",
    benchmark:
        "results/benchmarks/export_usd/{kind}_{name}.tsv"
    threads: 1
    resources:
        mem_mb=2000,
    script:
        "../scripts/export_usd.py"


rule export_glb:
    """The neutral mesh with the example meshes as morph targets and their weights in every frame (glTF 2.0): the
    example weights themselves where the meshes are their blend (speech from the corpus animation), else fitted
    to the meshes."""
    input:
        unpack(glb_inputs),
        examples="results/meshik/examples.npz",
    output:
        glb="results/{kind}/{name}/animation.glb",
        weights="results/{kind}/{name}/blendshape_weights.npz",
        fit="results/{kind}/{name}/blendshape_fit.json",
    params:
        code=library_code("export_glb.py"),
        fps=export_fps,
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/export_glb/{kind}_{name}.log",
    benchmark:
        "results/benchmarks/export_glb/{kind}_{name}.tsv"
    threads: 1
    resources:
        mem_mb=2000,
    script:
        "../scripts/export_glb.py"


rule export_arkit_csv:
    """ARKit blendshape curves from the fitted weights, in the Live Link Face CSV layout: one column per ARKit-named
    example (arkit.csv), and the app's fixed 52-shape take (livelinkface.csv)."""
    input:
        "results/{kind}/{name}/blendshape_weights.npz",
    output:
        arkit="results/{kind}/{name}/arkit.csv",
        live_link="results/{kind}/{name}/livelinkface.csv",
    params:
        code=library_code("export_arkit_csv.py"),
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/export_arkit_csv/{kind}_{name}.log",
    benchmark:
        "results/benchmarks/export_arkit_csv/{kind}_{name}.tsv"
    threads: 1
    resources:
        mem_mb=500,
    script:
        "../scripts/export_arkit_csv.py"


rule export_timeline:
    """The word, phone and viseme timeline (TSV and JSON) lip-sync tools read."""
    input:
        "results/speech/{name}/alignment.TextGrid",
    output:
        tsv="results/speech/{name}/timeline.tsv",
        json="results/speech/{name}/timeline.json",
    params:
        code=library_code("export_timeline.py"),
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/export_timeline/{name}.log",
    benchmark:
        "results/benchmarks/export_timeline/{name}.tsv"
    threads: 1
    resources:
        mem_mb=300,
    script:
        "../scripts/export_timeline.py"
