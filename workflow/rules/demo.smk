"""The embedded demo studio: a synthetic speaker, their rig, recordings and all the truth."""


rule demo_rig:
    """The face rig as example meshes: neutral, one PLY per ARKit-named expression, features, regions."""
    output:
        folder=directory(f"{DEMO}/rig"),
        cache=f"{DEMO}/rig.npz",
    params:
        code=library_code("demo_rig.py"),
        seed=config["demo"]["seed"],
        rig=config["demo"]["rig"],
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/demo_rig.log",
    benchmark:
        "results/benchmarks/demo_rig.tsv"
    threads: 1
    resources:
        mem_mb=1000,
    script:
        "../scripts/demo_rig.py"


rule demo_record_corpus:
    """Speak the corpus sentences and perform them: audio, transcript, the user's 48 clicks, and the truth."""
    input:
        rig=f"{DEMO}/rig.npz",
    output:
        truth=f"{DEMO}/truth/corpus.npz",
        audio=f"{DEMO}/corpus.wav",
        transcript=f"{DEMO}/corpus.txt",
        points=f"{DEMO}/points.json",
    params:
        code=library_code("demo_record.py"),
        seed=config["demo"]["seed"],
        seconds=config["demo"]["seconds"],
        held_out=config["demo"]["held_out"],
        size=(config["demo"]["width"], config["demo"]["height"]),
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/demo_record_corpus.log",
    benchmark:
        "results/benchmarks/demo_record_corpus.tsv"
    threads: 1
    resources:
        mem_mb=1000 + int(4 * config["demo"]["seconds"]),  # peak 2.4 GB measured at 600 s (benchmarks/long_corpus.py)
    script:
        "../scripts/demo_record.py"


rule demo_record_held_out:
    """Speak and perform one held-out sentence, never part of the corpus."""
    input:
        rig=f"{DEMO}/rig.npz",
    output:
        truth=f"{DEMO}/truth/heldout/{{held_out}}.npz",
        audio=f"{DEMO}/heldout/{{held_out}}/audio.wav",
        transcript=f"{DEMO}/heldout/{{held_out}}/transcript.txt",
    params:
        code=library_code("demo_record.py"),
        seed=config["demo"]["seed"],
        held_out=config["demo"]["held_out"],
        size=(config["demo"]["width"], config["demo"]["height"]),
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/demo_record_held_out/{held_out}.log",
    benchmark:
        "results/benchmarks/demo_record_held_out/{held_out}.tsv"
    threads: 1
    resources:
        mem_mb=1500,
    script:
        "../scripts/demo_record.py"


rule demo_film_chunk:
    """Render one chunk of frames of a recording to H.264."""
    input:
        truth=demo_truth,
        rig=f"{DEMO}/rig.npz",
    output:
        temp(f"{DEMO}/film/{{recording}}/{{chunk}}.mp4"),
    params:
        code=library_code("demo_film_chunk.py"),
        seed=config["demo"]["seed"],
        size=(config["demo"]["width"], config["demo"]["height"]),
        supersample=config["demo"]["supersample"],
        chunks=film_chunk_count,
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/demo_film/{recording}_{chunk}.log",
    benchmark:
        "results/benchmarks/demo_film/{recording}_{chunk}.tsv"
    threads: 1
    resources:
        mem_mb=1200,
    script:
        "../scripts/demo_film_chunk.py"


rule demo_corpus_video:
    """Join the corpus chunks and mux its audio: the talking-face video a camera would have recorded."""
    input:
        chunks=demo_film_chunks("corpus"),
        audio=f"{DEMO}/corpus.wav",
    output:
        f"{DEMO}/corpus.mp4",
    params:
        code=library_code("demo_video.py"),
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/demo_corpus_video.log",
    benchmark:
        "results/benchmarks/demo_corpus_video.tsv"
    threads: 1
    resources:
        mem_mb=500,
    script:
        "../scripts/demo_video.py"


rule demo_held_out_video:
    """The true render of a held-out sentence with its audio."""
    input:
        chunks=demo_film_chunks("{held_out}"),
        audio=f"{DEMO}/heldout/{{held_out}}/audio.wav",
    output:
        f"{DEMO}/heldout/{{held_out}}/video.mp4",
    params:
        code=library_code("demo_video.py"),
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/demo_held_out_video/{held_out}.log",
    benchmark:
        "results/benchmarks/demo_held_out_video/{held_out}.tsv"
    threads: 1
    resources:
        mem_mb=500,
    script:
        "../scripts/demo_video.py"


rule demo_contact_sheet:
    """A picture of corpus frames spread over the recording, so anyone can see what the studio made."""
    input:
        video=f"{DEMO}/corpus.mp4",
        truth=f"{DEMO}/truth/corpus.npz",
    output:
        f"{DEMO}/contact_sheet.png",
    params:
        code=library_code("demo_contact_sheet.py"),
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/demo_contact_sheet.log",
    benchmark:
        "results/benchmarks/demo_contact_sheet.tsv"
    threads: 1
    resources:
        mem_mb=500,
    script:
        "../scripts/demo_contact_sheet.py"


rule demo:
    """The whole demo studio: rig, corpus, held-out sentences, truth and contact sheet."""
    input:
        f"{DEMO}/rig",
        f"{DEMO}/corpus.mp4",
        f"{DEMO}/corpus.txt",
        f"{DEMO}/points.json",
        f"{DEMO}/contact_sheet.png",
        expand(f"{DEMO}/heldout/{{held_out}}/{{name}}", held_out=HELD_OUT,
               name=["audio.wav", "transcript.txt", "video.mp4"]),
        expand(f"{DEMO}/truth/heldout/{{held_out}}.npz", held_out=HELD_OUT),
