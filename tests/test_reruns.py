"""Incremental reruns: after one setting of one stage changes, or one rule's script, the dry run plans exactly
that rule's jobs and every job downstream of them (from the workflow's own job graph), and nothing else."""
import re
import shutil
import subprocess
from collections import Counter

import pytest
import yaml
from conftest import HELD_OUT

# (the rule a setting belongs to, a config file changing only that setting), applied over the tiny preset
SETTINGS = [
    ("demo_record_corpus", {"demo": {"seconds": 11}}),
    ("demo_film_chunk", {"demo": {"supersample": 2}}),
    ("digitize", {"stabilize": {"size": [256, 192]}}),
    ("stabilize", {"stabilize": {"max_iterations": 2}}),
    ("flow", {"flow": {"method": "farneback"}}),
    ("mmm_build", {"mmm": {"prototypes": 12}}),
    ("mmm_analyze", {"mmm": {"analysis_prior": 2.0}}),
    ("synthesize_mouth", {"mmm": {"articulation": 1.3}}),
    ("meshik_prepare", {"meshes": {"simplify_to": 2000}}),
    ("track_drive name: heldout01", {"tracking": {"corrections": {"heldout01": {"5": [[100.0, 100.0]] * 48}}}}),
    ("meshik,meshik_corpus", {"meshik": {"smoothing": 0.5}}),  # the corpus animation is solved like a drive video
]


def run_snakemake(repo_root, folder, *arguments, snakefile=None, settings=None):
    """Snakemake on the tiny preset in ``folder``; ``settings`` (a Path to YAML) is applied over it."""
    configfiles = [str(repo_root / "tests/config/tiny.yaml")] + ([str(settings)] if settings else [])
    command = ["snakemake", "all", "-s", str(snakefile or repo_root / "Snakefile"), "--directory", str(folder),
               "--cores", "2", "--configfile", *configfiles, *arguments]
    result = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, (result.stdout + result.stderr)[-2000:]
    return result.stdout


def planned_jobs(repo_root, folder, *arguments, snakefile=None, settings=None):
    """{rule: job count} of a dry run, from its job table (the `all` target left out)."""
    output = run_snakemake(repo_root, folder, "-n", *arguments, snakefile=snakefile, settings=settings)
    if "Nothing to be done" in output:
        return Counter()
    table = output.split("Job stats:")[1].split("\n\n")[0]
    rows = [line.split() for line in table.splitlines()[3:]]
    return Counter({row[0]: int(row[1]) for row in rows if len(row) == 2 and row[0] not in ("total", "all")})


@pytest.fixture(scope="module")
def job_graph(repo_root, tiny_run):
    """The whole job graph of the tiny preset: ({job id: its label lines (rule, then wildcards)}, {job id: ids of
    the jobs that consume it})."""
    dot = run_snakemake(repo_root, tiny_run.parent, "--forceall", "--dag")
    rules = {int(node): label.split("\\n") for node, label in re.findall(r'^\s*(\d+)\[label = "([^"]*)"', dot, re.M)}
    consumers = {node: set() for node in rules}
    for source, target in re.findall(r"^\s*(\d+) -> (\d+)", dot, re.M):
        consumers[int(source)].add(int(target))
    assert len(rules) >= 70 and sum(map(len, consumers.values())) >= len(rules)
    return rules, consumers


def downstream_jobs(job_graph, rule):
    """{rule: job count} of every job of ``rule`` and every job that (transitively) consumes one of them.

    ``rule`` may name one job by a wildcard after the rule name, ``"track_drive name: heldout01"``, or several
    rules apart by commas, ``"meshik,meshik_corpus"``.
    """
    rules, consumers = job_graph
    names, _, wildcard = rule.partition(" ")
    reached = {node for node, label in rules.items()
               if label[0] in names.split(",") and (not wildcard or wildcard in label[1:])}
    assert reached, f"no job of rule {rule}"
    frontier = list(reached)
    while frontier:
        for consumer in consumers[frontier.pop()]:
            if consumer not in reached:
                reached.add(consumer)
                frontier.append(consumer)
    return Counter(rules[node][0] for node in reached if rules[node][0] != "all")


def test_the_finished_run_is_up_to_date(repo_root, tiny_run):
    assert planned_jobs(repo_root, tiny_run.parent) == Counter()


@pytest.mark.parametrize("rule, settings", SETTINGS, ids=[rule.split()[0] for rule, _ in SETTINGS])
def test_a_setting_edit_reruns_its_rule_and_what_follows_only(repo_root, tiny_run, job_graph, tmp_path, rule,
                                                              settings):
    override = tmp_path / "override.yaml"
    override.write_text(yaml.safe_dump(settings))
    planned = planned_jobs(repo_root, tiny_run.parent, settings=override)
    expected = downstream_jobs(job_graph, rule)
    assert planned == expected
    assert sum(expected.values()) < len(job_graph[0]) - 1 or rule.startswith("demo")  # not simply everything


def test_a_code_change_to_one_script_reruns_its_rule_and_what_follows_only(repo_root, tiny_run, job_graph, tmp_path):
    """Snakemake 9 reruns a `script:` rule when its script is newer than its outputs (the code trigger)."""
    workflow = tmp_path / "workflow_copy"
    workflow.mkdir()
    for name in ("Snakefile", "config.yaml"):
        shutil.copy2(repo_root / name, workflow / name)  # copy2 keeps the times: only the edited file is newer
    for name in ("workflow", "talkmesh"):  # the library too: each rule's params hold a digest of its code there
        shutil.copytree(repo_root / name, workflow / name, ignore=shutil.ignore_patterns("__pycache__"))
    script = workflow / "workflow/scripts/paste_face.py"
    script.write_text(script.read_text() + "# an edit\n")
    planned = planned_jobs(repo_root, tiny_run.parent, snakefile=workflow / "Snakefile")
    assert planned == downstream_jobs(job_graph, "paste_face")
    assert planned["paste_face"] == len(HELD_OUT) and "synthesize_mouth" not in planned


def test_a_library_edit_reruns_the_rules_that_import_it_and_what_follows_only(repo_root, tiny_run, job_graph,
                                                                             tmp_path):
    """Each rule's params hold the digest of the talkmesh code its script runs: editing talkmesh/mmm/paste.py
    (imported by the paste_face and track_speech scripts only) reruns those rules and what follows, nothing else; a
    comment alone reruns nothing."""
    copy = tmp_path / "repository"
    copy.mkdir()
    for name in ("Snakefile", "config.yaml"):
        shutil.copy2(repo_root / name, copy / name)
    for name in ("workflow", "talkmesh"):  # copytree keeps the times: no script is newer than its outputs
        shutil.copytree(repo_root / name, copy / name, ignore=shutil.ignore_patterns("__pycache__"))
    module = copy / "talkmesh/mmm/paste.py"
    module.write_text(module.read_text() + "# a comment\n")
    assert not planned_jobs(repo_root, tiny_run.parent, snakefile=copy / "Snakefile")  # no code changed
    module.write_text(module.read_text() + "EDITED = True\n")
    planned = planned_jobs(repo_root, tiny_run.parent, snakefile=copy / "Snakefile")
    assert planned == downstream_jobs(job_graph, "paste_face,track_speech")
    assert planned["paste_face"] == planned["track_speech"] == len(HELD_OUT) and "synthesize_mouth" not in planned
    # the speaker aligner's HMMs realign utterances; the corpus's digitizing and alignment do not run them
    module.write_text(module.read_text().replace("EDITED = True\n", ""))
    aligner = copy / "talkmesh/corpus/speaker_align.py"
    aligner.write_text(aligner.read_text() + "EDITED = True\n")
    planned = planned_jobs(repo_root, tiny_run.parent, snakefile=copy / "Snakefile")
    assert planned["align_utterance"] == len(HELD_OUT)
    assert "digitize" not in planned and "align_corpus" not in planned
