"""Corpus stages: digitize, align, stabilize (perspective normalize), flow to the reference mouth image."""


rule digitize:
    """Decode the corpus video into lossless analysis-size frames, exact timing and 16 kHz mono audio."""
    input:
        corpus_videos,
    output:
        frames="results/corpus/frames.mkv",
        info="results/corpus/info.json",
        audio="results/corpus/audio.wav",
    params:
        code=library_code("digitize.py"),
        size=config["stabilize"]["size"],
        takes=take_settings(CORPUS_TAKES),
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
    """Force-align the corpus audio to its transcript, each take on its own: a TextGrid and the phone at every
    frame."""
    input:
        audio="results/corpus/audio.wav",
        transcript=corpus_transcripts,
        info="results/corpus/info.json",
    output:
        textgrid="results/corpus/alignment.TextGrid",
        labels="results/corpus/frame_phones.tsv",
    params:
        code=library_code("align_corpus.py"),
        takes=take_settings(CORPUS_TAKES),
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
        "../scripts/align_corpus.py"


rule speaker_aligner:
    """Learn the corpus speaker's voice, phone by phone, from the takes with known word timing (align.corpus_speaker):
    HMMs that realign his utterances."""
    input:
        audio="results/corpus/audio.wav",
        transcript=corpus_transcripts,
        info="results/corpus/info.json",
        textgrid="results/corpus/alignment.TextGrid",
    output:
        SPEAKER_ALIGNER,
    params:
        code=library_code("speaker_aligner.py"),
        takes=take_settings(CORPUS_TAKES),
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/speaker_aligner.log",
    benchmark:
        "results/benchmarks/speaker_aligner.tsv"
    threads: 1
    resources:
        mem_mb=1500,
    script:
        "../scripts/speaker_aligner.py"


rule align_utterance:
    """Force-align an utterance to animate (or recognize it first when it has no transcript); with
    align.corpus_speaker, realign it with the corpus speaker's phone models."""
    input:
        audio=utterance_audio,
        transcript=utterance_transcript_file,
        speaker=speaker_aligner,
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


if not USING_DEMO:

    # without the demo there is no truth for metrics_corpus: these write the real corpus's measures instead
    ruleorder: metrics_stabilize_real > metrics_corpus
    ruleorder: metrics_align_known > metrics_corpus

    rule metrics_stabilize_real:
        """A real corpus's stabilization without truth: rigid points' frame-to-frame motion in the stabilized
        frames beside the raw ones (LK within each take), the instrument's noise, the motion's scale and shear."""
        input:
            frames="results/corpus/frames.mkv",
            stabilized="results/corpus/stabilized.mkv",
            motion="results/corpus/head_motion.npz",
            info="results/corpus/info.json",
        output:
            "results/metrics/stabilize.json",
        params:
            code=library_code("metrics_stabilize_real.py"),
        conda:
            "../envs/talkmesh.yaml"
        log:
            "results/logs/metrics_stabilize_real.log",
        benchmark:
            "results/benchmarks/metrics_stabilize_real.tsv"
        threads: 1
        resources:
            mem_mb=1000,
        script:
            "../scripts/metrics_stabilize_real.py"

    rule metrics_align_known:
        """The corpus alignment's word boundaries against the clips' own word timing (.align transcripts); with
        align.corpus_speaker, the speaker aligner's check on its validation takes beside it."""
        input:
            textgrid="results/corpus/alignment.TextGrid",
            info="results/corpus/info.json",
            known=corpus_transcripts,
            speaker=speaker_aligner,
        output:
            "results/metrics/align.json",
        params:
            code=library_code("metrics_align_known.py"),
        conda:
            "../envs/talkmesh.yaml"
        log:
            "results/logs/metrics_align_known.log",
        benchmark:
            "results/benchmarks/metrics_align_known.tsv"
        threads: 1
        resources:
            mem_mb=500,
        script:
            "../scripts/metrics_align_known.py"
