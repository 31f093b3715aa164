"""Figures and tables for `snakemake --report results/report.html`: each output flagged report() has a caption
in workflow/report/."""


rule figure_mmm:
    """The MMM's prototype mouths and the PCA spectra of its shape and texture spaces."""
    input:
        "results/mmm/morphable.npz",
    output:
        prototypes=report("results/report/mmm/prototypes.png", caption="../report/mmm_prototypes.rst",
                          category="2 Mouth model (MMM)", labels={"figure": "prototypes"}),
        spectra=report("results/report/mmm/pca_spectra.png", caption="../report/mmm_spectra.rst",
                       category="2 Mouth model (MMM)", labels={"figure": "PCA spectra"}),
    params:
        code=library_code("figure_mmm.py"),
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/figure_mmm.log",
    benchmark:
        "results/benchmarks/figure_mmm.tsv"
    threads: 1
    resources:
        mem_mb=1000,
    script:
        "../scripts/figure_mmm.py"


rule figure_speech:
    """An utterance's alignment (waveform, words, phones) and its MMM trajectory against the phoneme targets."""
    input:
        audio=utterance_audio,
        textgrid="results/speech/{utt}/alignment.TextGrid",
        labels="results/speech/{utt}/frame_phones.tsv",
        model="results/mmm/model.npz",
        parameters="results/speech/{utt}/mmm_parameters.npz",
    output:
        alignment=report("results/report/speech/{utt}/alignment.png", caption="../report/alignment.rst",
                         category="1 Speech", subcategory="alignment", labels={"utterance": "{utt}"}),
        trajectory=report("results/report/speech/{utt}/trajectory.png", caption="../report/trajectory.rst",
                          category="1 Speech", subcategory="trajectory", labels={"utterance": "{utt}"}),
    params:
        code=library_code("figure_speech.py"),
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/figure_speech/{utt}.log",
    benchmark:
        "results/benchmarks/figure_speech/{utt}.tsv"
    threads: 1
    resources:
        mem_mb=1000,
    script:
        "../scripts/figure_speech.py"


rule figure_clip:
    """Tracking overlays and mesh stills of an utterance or a drive video."""
    input:
        unpack(preview_inputs),
    output:
        tracking=report("results/report/{kind}/{name}/tracking.png", caption="../report/tracking.rst",
                        category="3 Tracking", subcategory="{kind}", labels={"clip": "{kind}/{name}"}),
        meshes=report("results/report/{kind}/{name}/mesh_stills.png", caption="../report/mesh_stills.rst",
                      category="4 Meshes", subcategory="{kind}", labels={"clip": "{kind}/{name}"}),
    params:
        code=library_code("figure_clip.py"),
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/figure_clip/{kind}_{name}.log",
    benchmark:
        "results/benchmarks/figure_clip/{kind}_{name}.tsv"
    threads: 1
    resources:
        mem_mb=1500,
    script:
        "../scripts/figure_clip.py"


rule report_metrics:
    """Every metric table: the stages against the demo truth, each clip's measures, and the blendshape fit."""
    input:
        metric_files,
    output:
        report("results/report/metrics.html", caption="../report/metrics.rst", category="5 Measures",
               labels={"table": "all measures"}),
    params:
        code=library_code("report_metrics.py"),
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/report_metrics.log",
    benchmark:
        "results/benchmarks/report_metrics.tsv"
    threads: 1
    resources:
        mem_mb=300,
    script:
        "../scripts/report_metrics.py"


rule figure_benchmarks:
    """Wall time per rule from every job's benchmark file, drawn once the rest of the run is done."""
    input:
        report_inputs_before_benchmarks,
    output:
        report("results/report/benchmarks.png", caption="../report/benchmarks.rst", category="6 Speed",
               labels={"figure": "wall time per rule"}),
    params:
        code=library_code("figure_benchmarks.py"),
        folder="results/benchmarks",
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/figure_benchmarks.log",
    benchmark:
        "results/benchmarks/figure_benchmarks.tsv"
    threads: 1
    resources:
        mem_mb=500,
    script:
        "../scripts/figure_benchmarks.py"
