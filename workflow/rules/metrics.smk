"""Measures of each stage against the demo's ground truth: the only rules that read results/demo/truth/."""


rule metrics_corpus:
    """Alignment, stabilization and flow measured on the demo corpus."""
    input:
        truth=f"{DEMO}/truth/corpus.npz",
        textgrid="results/corpus/alignment.TextGrid",
        motion="results/corpus/head_motion.npz",
        mouth="results/corpus/mouth.mkv",
        flows=flow_chunk_files(),
    output:
        align="results/metrics/align.json",
        stabilize="results/metrics/stabilize.json",
        flow="results/metrics/flow.json",
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/metrics_corpus.log",
    threads: 1
    resources:
        mem_mb=3000,
    script:
        "../scripts/metrics_corpus.py"
