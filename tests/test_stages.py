"""The stage layer: the rule to rerun for a stale file, added to the library's error; nothing else changed."""
import re
from pathlib import Path

import numpy as np
import pytest

from talkmesh.core.errors import InputError
from talkmesh.io.records import read_npz, write_npz
from talkmesh.stages import PRODUCERS, job, producer_rule, rerun_hint

REPO = Path(__file__).resolve().parents[1]


def workflow_rules():
    text = "".join(path.read_text() for path in (REPO / "workflow" / "rules").glob("*.smk"))
    return set(re.findall(r"^\s*rule (\w+):", text, flags=re.MULTILINE))


def test_every_rule_the_stage_layer_names_is_a_rule_of_the_workflow():
    assert {rule for _, rule in PRODUCERS} <= workflow_rules()


@pytest.mark.parametrize("path, rule", [
    ("results/corpus/flow/000.exr", "flow"),
    ("/run/results/mmm/analysis/012.npz", "mmm_analyze"),
    ("results/speech/heldout01/track.npz", "track_speech"),
    ("results/drive/clip/track.npz", "track_drive"),
    ("results/corpus/track.npz", "track_corpus"),
    ("results/speech/u/mmm_parameters_viseme_lookup.npz", "synthesize_mouth_viseme_lookup"),
    ("results/speech/u/mmm_parameters.npz", "synthesize_mouth"),
    ("results/demo/truth/heldout/heldout02.npz", "demo_record_held_out"),
    ("results/drive/clip/meshes/000003.ply", "meshik"),
    ("my_results/mmm/model.npz", None),  # only results/ of the working folder
    ("corpus.mp4", None),
])
def test_producer_rule_maps_a_results_file_to_the_rule_that_writes_it(path, rule):
    assert producer_rule(path) == rule


def test_a_stale_results_file_gets_its_rule_and_keeps_the_library_message(tmp_path):
    path = tmp_path / "results" / "mmm" / "morphable.npz"
    path.parent.mkdir(parents=True)
    path.write_bytes(b"not a zip")
    with pytest.raises(InputError) as bare:
        read_npz(path, "rebuild the morphable model")
    with pytest.raises(InputError) as hinted, rerun_hint():
        read_npz(path, "rebuild the morphable model")
    assert str(hinted.value) == f"{bare.value}: snakemake --forcerun mmm_build"
    assert hinted.value.where == str(path) and hinted.value.stale == str(path)


def test_user_files_and_errors_not_marked_stale_pass_unchanged(tmp_path):
    user_file = tmp_path / "clicks.npz"
    user_file.write_bytes(b"damaged")
    with pytest.raises(InputError, match=r"clicks\.npz: is truncated or corrupt.*rebuild it$"), rerun_hint():
        read_npz(user_file)
    error = InputError("results/mmm/morphable.npz", "gives 3 mouth shapes for 4 prototypes", "lower mmm.prototypes")
    with pytest.raises(InputError) as raised, rerun_hint():
        raise error
    assert raised.value is error


def test_a_job_logs_the_message_with_the_rule_to_rerun(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    write_npz("weights.npz", {"weights": np.zeros((3, 2))})
    Path("results/corpus").mkdir(parents=True)
    Path("results/corpus/weights.npz").write_bytes(Path("weights.npz").read_bytes()[:40])
    with pytest.raises(InputError, match=r"forcerun meshik_corpus$"), job(tmp_path / "job.log"):
        read_npz("results/corpus/weights.npz", "solve the corpus animation again", keys=("weights",))
    assert "results/corpus/weights.npz: is truncated or corrupt" in (tmp_path / "job.log").read_text()
    assert "snakemake --forcerun meshik_corpus" in (tmp_path / "job.log").read_text()


def test_a_held_out_sentence_performs_with_its_own_seed():
    from talkmesh.studio.demo import held_out_seed

    seeds = [held_out_seed(7, number) for number in range(1, 6)] + [held_out_seed(8, 1)]
    assert len(set(seeds)) == len(seeds) and 7 not in seeds and 8 not in seeds
    assert held_out_seed(7, 3) == 7003  # the demo's held-out truths depend on it: unchanged


def test_the_summary_stage_writes_the_tracking_and_mesh_measures_apart(tmp_path):
    import json

    from talkmesh.stages.metrics import metrics_summary

    paths = []
    for number, frames in enumerate((2, 6)):
        paths.append(tmp_path / f"{number}.json")
        paths[-1].write_text(json.dumps({"point_error_mean_px": float(number), "face_vertex_error_mean_percent": 1.0,
                                         "frames": frames}))
    metrics_summary(paths, tmp_path / "meshik.json", track_path=tmp_path / "track.json")
    assert json.loads((tmp_path / "track.json").read_text()) == {"point_error_mean_px": 0.75, "frames": 8}
    assert json.loads((tmp_path / "meshik.json").read_text()) == {"face_vertex_error_mean_percent": 1.0, "frames": 8}
    metrics_summary(paths, tmp_path / "speech.json")
    assert (tmp_path / "speech.json").read_bytes() == (tmp_path / "meshik.json").read_bytes()


def test_the_library_digest_follows_imports_at_any_depth_and_nothing_else(tmp_path):
    from talkmesh.stages.code import library_digest, library_files

    library = tmp_path / "talkmesh"
    (library / "low").mkdir(parents=True)
    (library / "__init__.py").write_text("")
    (library / "low" / "__init__.py").write_text("")
    (library / "low" / "deep.py").write_text("VALUE = 1\n")
    (library / "low" / "other.py").write_text("VALUE = 2\n")
    (library / "middle.py").write_text("def late():\n    from talkmesh.low import deep\n    return deep.VALUE\n")
    script = tmp_path / "script.py"
    script.write_text("from talkmesh.middle import late\nimport numpy\n")
    files = [Path(path).relative_to(library).as_posix() for path in library_files(script, library)]
    assert files == ["__init__.py", "low/__init__.py", "low/deep.py", "middle.py"]  # a lazy import counts
    before = library_digest(script, library)
    (library / "low" / "other.py").write_text("VALUE = 3\n")
    assert library_digest(script, library) == before
    (library / "low" / "deep.py").write_text('"""What it holds."""\nVALUE = 1  # one\n')
    assert library_digest(script, library) == before  # a docstring or a comment runs nothing
    (library / "low" / "deep.py").write_text("VALUE = 4\n")
    assert library_digest(script, library) != before


def test_every_script_rule_has_its_library_digest_in_its_params():
    text = "".join(path.read_text() for path in (REPO / "workflow" / "rules").glob("*.smk"))
    scripts = re.findall(r'script:\s*"\.\./scripts/(\w+\.py)"', text)
    digests = re.findall(r'code=library_code\("(\w+\.py)"\)', text)
    assert scripts and sorted(scripts) == sorted(digests)
