"""The Multidimensional Morphable Model: build, analyze the corpus, learn trajectories, synthesize mouths."""


rule mmm_build:
    """Prototype mouths (PCA and k-means), their flows, and the shape and texture PCA."""
    input:
        mouth="results/corpus/mouth.mkv",
        flows=flow_chunk_files(),
        labels="results/corpus/frame_phones.tsv",
        motion="results/corpus/head_motion.npz",
    output:
        "results/mmm/morphable.npz",
    params:
        code=library_code("mmm_build.py"),
        prototypes=config["mmm"]["prototypes"],
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/mmm_build.log",
    benchmark:
        "results/benchmarks/mmm_build.tsv"
    threads: 1
    resources:
        mem_mb=3000,
    script:
        "../scripts/mmm_build.py"


rule mmm_analyze:
    """The shape and texture parameters that reproduce each corpus frame of one chunk."""
    input:
        model="results/mmm/morphable.npz",
        mouth="results/corpus/mouth.mkv",
        flows=flow_chunk_files(),
    output:
        "results/mmm/analysis/{chunk}.npz",
    params:
        code=library_code("mmm_analyze.py"),
        chunks=config["mmm"]["analysis_chunks"],
        prior=config["mmm"]["analysis_prior"],
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/mmm_analyze/{chunk}.log",
    benchmark:
        "results/benchmarks/mmm_analyze/{chunk}.tsv"
    threads: 1
    resources:
        mem_mb=2000,
    script:
        "../scripts/mmm_analyze.py"


rule mmm_train:
    """Per-phoneme Gaussians in MMM space, with smoothness and variances trained on held-out sentences."""
    input:
        analysis=analysis_chunk_files(),
        labels="results/corpus/frame_phones.tsv",
        audio="results/corpus/audio.wav",
        track="results/corpus/track.npz",  # where the corpus's lips close (talkmesh/mmm/closures.py)
    output:
        model="results/mmm/model.npz",
        metrics="results/metrics/mmm.json",
    params:
        code=library_code("mmm_train.py"),
        trajectory=config["mmm"]["trajectory"],
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/mmm_train.log",
    benchmark:
        "results/benchmarks/mmm_train.tsv"
    threads: 1
    resources:
        mem_mb=2000,
    script:
        "../scripts/mmm_train.py"


rule synthesize_mouth:
    """The mouth video of an utterance: its phoneme trajectory rendered by the MMM."""
    input:
        morphable="results/mmm/morphable.npz",
        model="results/mmm/model.npz",
        labels="results/speech/{utt}/frame_phones.tsv",
        audio=utterance_audio,
    output:
        mouth="results/speech/{utt}/mouth.mkv",
        parameters="results/speech/{utt}/mmm_parameters.npz",
    params:
        code=library_code("synthesize_mouth.py"),
        fps=SPEECH_FPS,
        method="trajectory",
        articulation=config["mmm"]["articulation"],
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/synthesize_mouth/{utt}.log",
    benchmark:
        "results/benchmarks/synthesize_mouth/{utt}.tsv"
    threads: 1
    resources:
        mem_mb=2000,
    script:
        "../scripts/synthesize_mouth.py"


rule synthesize_mouth_viseme_lookup:
    """The baseline mouth video of an utterance: each phone's nearest prototype held, no trajectory model."""
    input:
        morphable="results/mmm/morphable.npz",
        model="results/mmm/model.npz",
        labels="results/speech/{utt}/frame_phones.tsv",
    output:
        mouth="results/speech/{utt}/mouth_viseme_lookup.mkv",
        parameters="results/speech/{utt}/mmm_parameters_viseme_lookup.npz",
    params:
        code=library_code("synthesize_mouth.py"),
        fps=SPEECH_FPS,
        method="viseme_lookup",
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/synthesize_mouth_viseme_lookup/{utt}.log",
    benchmark:
        "results/benchmarks/synthesize_mouth_viseme_lookup/{utt}.tsv"
    threads: 1
    resources:
        mem_mb=2000,
    script:
        "../scripts/synthesize_mouth.py"


rule paste_face:
    """The synthesized mouth pasted onto the still corpus head, colours matched, with the utterance's audio."""
    input:
        mouth="results/speech/{utt}/mouth.mkv",
        stabilized="results/corpus/stabilized.mkv",
        motion="results/corpus/head_motion.npz",
        labels="results/corpus/frame_phones.tsv",
        audio=utterance_audio,
    output:
        "results/speech/{utt}/face.mp4",
    params:
        code=library_code("paste_face.py"),
        fps=SPEECH_FPS,
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/paste_face/{utt}.log",
    benchmark:
        "results/benchmarks/paste_face/{utt}.tsv"
    threads: 1
    resources:
        mem_mb=1500,
    script:
        "../scripts/paste_face.py"
