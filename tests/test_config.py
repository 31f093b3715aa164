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



@pytest.mark.parametrize("section", ["mmm.trajectory", "meshik"])
def test_the_schema_config_yaml_and_the_settings_objects_give_the_same_defaults(defaults, section):
    """config.yaml and the schema document each default; the library's settings object repeats it: all agree."""
    import dataclasses

    from talkmesh.core.settings import SECTIONS

    config, schema_path = defaults
    schema = yaml.safe_load(schema_path.read_text())
    values, properties = config, schema
    for key in section.split("."):
        values, properties = values[key], properties["properties"][key]
    settings = SECTIONS[section]
    fields = {field.name: field.default if field.default is not dataclasses.MISSING else field.default_factory()
              for field in dataclasses.fields(settings)}
    assert set(values) == set(fields) | set(settings.OTHER_KEYS)  # every key is a setting or named as another
    documented = {key: spec["default"] for key, spec in properties["properties"].items() if "default" in spec}
    assert set(fields) <= set(documented)
    for name, default in fields.items():
        assert default == values[name] == documented[name], f"{section}.{name}"
    assert all(documented[key] == values[key] for key in documented)
