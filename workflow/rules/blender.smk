"""Optional deliverables made by Blender itself (export.blend, export.fbx); Blender runs in its own environment
(bash tools/blender/install.sh, or export.blender_python)."""


rule export_blend:
    """A .blend of the glTF morph animation (shape keys keyed on every video frame, the scene at the video's rate
    and range) with the speech audio packed in as a sound strip, made by Blender 4.5."""
    input:
        unpack(blender_inputs),
    output:
        "results/{kind}/{name}/animation.blend",
    params:
        code=library_code("export_blend.py"),
        fps=export_fps,
        python=config["export"]["blender_python"],
        format="blend",
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/export_blend/{kind}_{name}.log",
    benchmark:
        "results/benchmarks/export_blend/{kind}_{name}.tsv"
    threads: 1
    resources:
        mem_mb=3000,
    script:
        "../scripts/export_blend.py"


rule export_fbx:
    """FBX of the glTF morph animation (the mesh, its blend shapes and their baked animation), for Maya, Unity and
    Unreal, written by Blender 4.5's exporter."""
    input:
        unpack(blender_inputs),
    output:
        "results/{kind}/{name}/animation.fbx",
    params:
        code=library_code("export_blend.py"),
        fps=export_fps,
        python=config["export"]["blender_python"],
        format="fbx",
    conda:
        "../envs/talkmesh.yaml"
    log:
        "results/logs/export_fbx/{kind}_{name}.log",
    benchmark:
        "results/benchmarks/export_fbx/{kind}_{name}.tsv"
    threads: 1
    resources:
        mem_mb=3000,
    script:
        "../scripts/export_blend.py"
