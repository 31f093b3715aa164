"""Configuration checking: a wrong key or type stops the run with a message that names the key."""
import copy
import subprocess

import pytest
import yaml

from talkmesh.core.errors import InputError
from talkmesh.core.settings import validate_config


@pytest.fixture
def defaults(repo_root):
    return yaml.safe_load((repo_root / "config.yaml").read_text()), repo_root / "workflow/schemas/config.schema.yaml"


def test_the_shipped_defaults_are_valid(defaults):
    config, schema = defaults
    validate_config(config, schema)


@pytest.mark.parametrize("change, named", [
    (lambda c: c["demo"].update(sede=1), "demo.sede"),
    (lambda c: c.update(bogus=1), "config key bogus"),
    (lambda c: c["demo"].update(seed="abc"), "demo.seed"),
    (lambda c: c["demo"].update(width=641), "demo.width"),
    (lambda c: c["demo"].update(seconds=-5), "demo.seconds"),
    (lambda c: c["meshes"].update(simplify_to="many"), "meshes.simplify_to"),
    (lambda c: c["utterances"].update({"../escape": {"audio": "a.wav"}}), "utterances"),
    (lambda c: c["drive"].update(clip={"points": None}), "drive.clip"),
    (lambda c: c.pop("demo"), "demo"),
])
def test_a_wrong_setting_is_named(defaults, change, named):
    config, schema = copy.deepcopy(defaults[0]), defaults[1]
    change(config)
    with pytest.raises(InputError, match=named.replace(".", r"\.")):
        validate_config(config, schema)


def test_snakemake_stops_at_start_up_on_a_wrong_key(repo_root, tmp_path):
    result = subprocess.run(["snakemake", "-s", str(repo_root / "Snakefile"), "--directory", str(tmp_path), "-n",
                             "--cores", "1", "--config", "demo={seed: abc}"], capture_output=True, text=True)
    assert result.returncode != 0
    assert "config key demo.seed" in result.stdout + result.stderr
    assert not (tmp_path / "results").exists()

