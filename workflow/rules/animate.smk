"""Tracking and MeshIK: from a face video to one 3D mesh per frame."""


rule meshik_prepare:
    """Load and check the example meshes, optionally decimate them to one shared connectivity."""
    input:
        unpack(example_inputs),
    output:
        "results/meshik/examples.npz",
    params:
        code=library_code("meshik_prepare.py"),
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


rule corpus_points:
    """The 48 points on a real corpus's first frame, found by the face landmark detector (tracking.points: null)."""
    input:
        video=CORPUS_VIDEO,
    output:
        "results/corpus/points.json",
    params:
        code=library_code("corpus_points.py"),
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/corpus_points.log",
    benchmark:
        "results/benchmarks/corpus_points.tsv"
    threads: 1
    resources:
        mem_mb=1000,
    script:
        "../scripts/corpus_points.py"


rule track_drive:
    """Track the 48 feature points through a drive video, head motion removed."""
    input:
        unpack(drive_points),
        video=drive_video,
    output:
        "results/drive/{name}/track.npz",
    params:
        code=library_code("track.py"),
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
        code=library_code("track_speech.py"),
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
    """One mesh per frame of a drive video or (with meshik.speech_from: face_video) a synthesized utterance,
    by MeshIK over the example meshes."""
    input:
        examples="results/meshik/examples.npz",
        track="results/{kind}/{name}/track.npz",
    output:
        meshes=directory("results/{kind}/{name}/meshes"),
        weights="results/{kind}/{name}/weights.npz",
    wildcard_constraints:
        kind="drive|speech" if SPEECH_FROM == "face_video" else "drive",
    params:
        code=library_code("meshik.py"),
        settings=lambda wildcards: meshik_settings(config, wildcards.kind),
        field_of_view_deg=config["tracking"]["field_of_view_deg"],
        moving_head=lambda wildcards: wildcards.kind == "drive",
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


rule track_corpus:
    """Track the 48 points through the corpus video from the user's clicks: the corpus's own animation, which
    the speech meshes are learnt from (meshik.speech_from: corpus_animation); a corpus of many takes take by take."""
    input:
        videos=corpus_videos,
        info="results/corpus/info.json",
        points=CORPUS_POINTS,
        head_motion="results/corpus/head_motion.npz",
    output:
        "results/corpus/track.npz",
    params:
        code=library_code("track_corpus.py"),
        corrections=config["tracking"]["corrections"].get("corpus", {}),
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/track_corpus.log",
    benchmark:
        "results/benchmarks/track_corpus.tsv"
    threads: 1
    resources:
        mem_mb=1500,
    script:
        "../scripts/track_corpus.py"


rule meshik_corpus:
    """The example weights of every corpus frame, by MeshIK on its tracked points, solved like a drive video's
    (meshik.drive, then meshik.corpus settings)."""
    input:
        examples="results/meshik/examples.npz",
        track="results/corpus/track.npz",
    output:
        weights="results/corpus/weights.npz",
    params:
        code=library_code("meshik.py"),
        settings=meshik_settings(config, "corpus"),
        field_of_view_deg=config["tracking"]["field_of_view_deg"],
        moving_head=True,
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/meshik_corpus.log",
    benchmark:
        "results/benchmarks/meshik_corpus.tsv"
    threads: 1
    resources:
        mem_mb=2000,
    script:
        "../scripts/meshik.py"


rule speech_train:
    """The speech model of the corpus animation's example weights: the MMM's (mmm.trajectory, then the
    meshik.speech_trajectory overrides), the phone-window regression or the phoneme trajectories, trained on it."""
    input:
        weights="results/corpus/weights.npz",
        labels="results/corpus/frame_phones.tsv",
        examples="results/meshik/examples.npz",
        audio="results/corpus/audio.wav",
        track="results/corpus/track.npz",
    output:
        model="results/meshik/speech_model.npz",
        metrics="results/metrics/speech_trajectory.json",
    params:
        code=library_code("speech_train.py"),
        trajectory=config["mmm"]["trajectory"] | config["meshik"]["speech_trajectory"],
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/speech_train.log",
    benchmark:
        "results/benchmarks/speech_train.tsv"
    threads: 1
    resources:
        mem_mb=1500,
    script:
        "../scripts/speech_train.py"


if SPEECH_FROM == "corpus_animation":

    rule speech_meshes:
        """One mesh per frame of an utterance: its example weights synthesized from its phones by the trajectory
        model of the corpus animation (the eyes and brows as the corpus frames behind its face video have them),
        the examples blended by them."""
        input:
            examples="results/meshik/examples.npz",
            model="results/meshik/speech_model.npz",
            labels="results/speech/{name}/frame_phones.tsv",
            corpus_weights="results/corpus/weights.npz",
            corpus_labels="results/corpus/frame_phones.tsv",
            audio=utterance_audio,
        output:
            meshes=directory("results/speech/{name}/meshes"),
            weights="results/speech/{name}/weights.npz",
        params:
            code=library_code("speech_meshes.py"),
        conda:
            "../envs/talkmesh.yaml"
        log:
            "results/logs/speech_meshes/{name}.log",
        benchmark:
            "results/benchmarks/speech_meshes/{name}.tsv"
        threads: 1
        resources:
            mem_mb=1500,
        script:
            "../scripts/speech_meshes.py"
