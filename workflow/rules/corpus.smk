"""Corpus stages: digitize, align, stabilize (perspective normalize), flow to the reference mouth image."""


rule digitize:
    """Decode the corpus video into lossless analysis-size frames, exact timing and 16 kHz mono audio."""
    input:
        CORPUS_VIDEO,
    output:
        frames="results/corpus/frames.mkv",
        info="results/corpus/info.json",
        audio="results/corpus/audio.wav",
    params:
        code=library_code("digitize.py"),
        size=config["stabilize"]["size"],
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/digitize.log",
    benchmark:
        "results/benchmarks/digitize.tsv"
    threads: 1
    resources:
        mem_mb=1000,
    script:
        "../scripts/digitize.py"


rule align_corpus:
    """Force-align the corpus audio to its transcript: a TextGrid and the phone at every frame."""
    input:
        audio="results/corpus/audio.wav",
        transcript=CORPUS_TRANSCRIPT,
        info="results/corpus/info.json",
    output:
        textgrid="results/corpus/alignment.TextGrid",
        labels="results/corpus/frame_phones.tsv",
    params:
        code=library_code("align.py"),
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/align_corpus.log",
    benchmark:
        "results/benchmarks/align_corpus.tsv"
    threads: 1
    resources:
        mem_mb=1500,
    script:
        "../scripts/align.py"


rule align_utterance:
    """Force-align an utterance to animate (or recognize it first when it has no transcript)."""
    input:
        audio=utterance_audio,
        transcript=utterance_transcript_file,
    output:
        textgrid="results/speech/{utt}/alignment.TextGrid",
        labels="results/speech/{utt}/frame_phones.tsv",
    params:
        code=library_code("align.py"),
        text=utterance_transcript_text,
        fps=SPEECH_FPS,
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/align_utterance/{utt}.log",
    benchmark:
        "results/benchmarks/align_utterance/{utt}.tsv"
    threads: 1
    resources:
        mem_mb=1000,
    script:
        "../scripts/align.py"


rule stabilize:
    """Remove head motion: one planar homography per frame against the first, frames warped still, mouth cut out."""
    input:
        frames="results/corpus/frames.mkv",
        info="results/corpus/info.json",
    output:
        motion="results/corpus/head_motion.npz",
        stabilized="results/corpus/stabilized.mkv",
        mouth="results/corpus/mouth.mkv",
    params:
        code=library_code("stabilize.py"),
        mask=config["stabilize"]["mask"],
        method=config["stabilize"]["method"],
        robust=config["stabilize"]["robust"],
        max_iterations=config["stabilize"]["max_iterations"],
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/stabilize.log",
    benchmark:
        "results/benchmarks/stabilize.tsv"
    threads: 1
    resources:
        mem_mb=1500,
    script:
        "../scripts/stabilize.py"


rule flow:
    """Dense flow from the reference mouth image to every stabilized frame of one chunk, as EXR."""
    input:
        mouth="results/corpus/mouth.mkv",
    output:
        "results/corpus/flow/{chunk}.exr",
    params:
        code=library_code("flow.py"),
        method=config["flow"]["method"],
        chunks=config["flow"]["chunks"],
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/flow/{chunk}.log",
    benchmark:
        "results/benchmarks/flow/{chunk}.tsv"
    threads: 1
    resources:
        mem_mb=1500,
    script:
        "../scripts/flow.py"
