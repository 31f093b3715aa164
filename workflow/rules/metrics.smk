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
    params:
        code=library_code("metrics_corpus.py"),
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/metrics_corpus.log",
    benchmark:
        "results/benchmarks/metrics_corpus.tsv"
    threads: 1
    resources:
        mem_mb=3000,
    script:
        "../scripts/metrics_corpus.py"


rule metrics_animation:
    """Tracking and meshes of a demo held-out sentence (its true render driven, or its synthesized face)
    against the true points and meshes, beside a neutral-face and a mean-viseme baseline (each frame the mean
    true corpus mesh of its viseme)."""
    input:
        truth=f"{DEMO}/truth/heldout/{{name}}.npz",
        corpus_truth=f"{DEMO}/truth/corpus.npz",
        track="results/{kind}/{name}/track.npz",
        meshes="results/{kind}/{name}/meshes",
        rig=f"{DEMO}/rig",
    output:
        "results/{kind}/{name}/metrics.json",
    params:
        code=library_code("metrics_animation.py"),
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/metrics_animation/{kind}_{name}.log",
    benchmark:
        "results/benchmarks/metrics_animation/{kind}_{name}.tsv"
    threads: 1
    resources:
        mem_mb=2000,
    script:
        "../scripts/metrics_animation.py"


rule metrics_drive_summary:
    """Tracking and MeshIK measures over all the demo's held-out renders."""
    input:
        expand("results/drive/{name}/metrics.json", name=HELD_OUT),
    output:
        track="results/metrics/track.json",
        meshik="results/metrics/meshik.json",
    params:
        code=library_code("metrics_summary.py"),
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/metrics_drive_summary.log",
    benchmark:
        "results/benchmarks/metrics_drive_summary.tsv"
    threads: 1
    resources:
        mem_mb=200,
    script:
        "../scripts/metrics_summary.py"


rule metrics_speech_summary:
    """End-to-end lip vertex error of the speech path over the demo's held-out sentences."""
    input:
        expand("results/speech/{name}/metrics.json", name=HELD_OUT),
    output:
        "results/metrics/speech.json",
    params:
        code=library_code("metrics_summary.py"),
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/metrics_speech_summary.log",
    benchmark:
        "results/benchmarks/metrics_speech_summary.tsv"
    threads: 1
    resources:
        mem_mb=200,
    script:
        "../scripts/metrics_summary.py"


rule metrics_speech_video:
    """The synthesized mouth of a demo held-out sentence, and the viseme-lookup baseline's, frame by frame
    against the true render brought into the corpus's stabilized frame: mouth PSNR/SSIM, lip-landmark error,
    /p b m/ closures (closed-lip thresholds learnt from the corpus's own frames), audio-video lag."""
    input:
        truth=f"{DEMO}/truth/heldout/{{utt}}.npz",
        corpus_truth=f"{DEMO}/truth/corpus.npz",
        analysis=analysis_chunk_files(),
        labels="results/corpus/frame_phones.tsv",
        render=f"{DEMO}/heldout/{{utt}}/video.mp4",
        stabilized="results/corpus/stabilized.mkv",
        motion="results/corpus/head_motion.npz",
        info="results/corpus/info.json",
        points=CORPUS_POINTS,
        morphable="results/mmm/morphable.npz",
        mouth="results/speech/{utt}/mouth.mkv",
        parameters="results/speech/{utt}/mmm_parameters.npz",
        baseline_mouth="results/speech/{utt}/mouth_viseme_lookup.mkv",
        baseline_parameters="results/speech/{utt}/mmm_parameters_viseme_lookup.npz",
        face="results/speech/{utt}/face.mp4",
    output:
        "results/speech/{utt}/mmm_metrics.json",
    params:
        code=library_code("metrics_speech_video.py"),
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/metrics_speech_video/{utt}.log",
    benchmark:
        "results/benchmarks/metrics_speech_video/{utt}.tsv"
    threads: 1
    resources:
        mem_mb=1500,
    script:
        "../scripts/metrics_speech_video.py"


rule metrics_speech_video_summary:
    """Synthesized mouth videos over the demo's held-out sentences, beside the viseme-lookup baseline."""
    input:
        expand("results/speech/{utt}/mmm_metrics.json", utt=HELD_OUT),
    output:
        "results/metrics/speech_video.json",
    params:
        code=library_code("metrics_speech_video_summary.py"),
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/metrics_speech_video_summary.log",
    benchmark:
        "results/benchmarks/metrics_speech_video_summary.tsv"
    threads: 1
    resources:
        mem_mb=200,
    script:
        "../scripts/metrics_speech_video_summary.py"


# --- a real speaker: his test sentences against his own video (no truth) --------------------------------------

REAL_TEST_SENTENCES = [] if USING_DEMO else sorted(set(UTTERANCES) & set(DRIVE))


rule metrics_real_sentence:
    """A real speaker's test sentence (an utterance with a drive video of the same name) against a landmark detector
    on its video: speech, drive and mean-viseme lip opening, tracking, and the synthesized mouth (and the
    viseme-lookup baseline's) against the real."""
    input:
        video=lambda wildcards: DRIVE[wildcards.utt]["video"],
        speech_weights="results/speech/{utt}/weights.npz",
        speech_labels="results/speech/{utt}/frame_phones.tsv",
        alignment="results/speech/{utt}/alignment.TextGrid",
        known_timing=utterance_known_timing,
        drive_weights="results/drive/{utt}/weights.npz",
        drive_track="results/drive/{utt}/track.npz",
        examples="results/meshik/examples.npz",
        corpus_weights="results/corpus/weights.npz",
        corpus_labels="results/corpus/frame_phones.tsv",
        morphable="results/mmm/morphable.npz",
        mouth="results/speech/{utt}/mouth.mkv",
        baseline_mouth="results/speech/{utt}/mouth_viseme_lookup.mkv",
        closure_thresholds="results/metrics/real_closure_thresholds.json",
        stabilized="results/corpus/stabilized.mkv",
        motion="results/corpus/head_motion.npz",
        info="results/corpus/info.json",
        points=CORPUS_POINTS,
    output:
        "results/speech/{utt}/real_metrics.json",
    params:
        code=library_code("metrics_real_sentence.py"),
        speech_fps=SPEECH_FPS,
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/metrics_real_sentence/{utt}.log",
    benchmark:
        "results/benchmarks/metrics_real_sentence/{utt}.tsv"
    threads: 1
    resources:
        mem_mb=1500,
    script:
        "../scripts/metrics_real_sentence.py"


rule metrics_real_closure_thresholds:
    """The landmark detector's closed-lip threshold on a real speaker's corpus (its /p b m/ and open-vowel frames),
    which judges the closures of his test sentences, real and synthesized."""
    input:
        stabilized="results/corpus/stabilized.mkv",
        labels="results/corpus/frame_phones.tsv",
        motion="results/corpus/head_motion.npz",
    output:
        "results/metrics/real_closure_thresholds.json",
    params:
        code=library_code("metrics_real_closure_thresholds.py"),
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/metrics_real_closure_thresholds.log",
    benchmark:
        "results/benchmarks/metrics_real_closure_thresholds.tsv"
    threads: 1
    resources:
        mem_mb=1500,
    script:
        "../scripts/metrics_real_closure_thresholds.py"


rule metrics_real_speaker:
    """A real speaker's test sentences summarized: frame-weighted means and the worst sentence."""
    input:
        sentences=expand("results/speech/{utt}/real_metrics.json", utt=REAL_TEST_SENTENCES),
        closure_thresholds="results/metrics/real_closure_thresholds.json",
    output:
        "results/metrics/real_speaker.json",
    params:
        code=library_code("metrics_real_speaker.py"),
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/metrics_real_speaker.log",
    benchmark:
        "results/benchmarks/metrics_real_speaker.tsv"
    threads: 1
    resources:
        mem_mb=200,
    script:
        "../scripts/metrics_real_speaker.py"
