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


def test_the_corpus_speaker_s_phone_models_need_a_corpus_with_known_word_timing(repo_root, tmp_path):
    # the demo corpus has a text transcript: nothing to learn his voice from
    result = subprocess.run(["snakemake", "-s", str(repo_root / "Snakefile"), "--directory", str(tmp_path), "-n",
                             "--cores", "1", "--config", "align={corpus_speaker: true}"], capture_output=True, text=True)
    assert result.returncode != 0
    text = result.stdout + result.stderr
    assert "config key align.corpus_speaker" in text and "set align.corpus_speaker to false" in text
    assert not (tmp_path / "results").exists()


@pytest.mark.parametrize("section, key, text, value", [
    ("demo", "seconds", "11", 11), ("demo", "seconds", "2.5", 2.5), ("meshik", "constraint_weight", "1e-2", 0.01),
    ("meshes", "simplify_to", "null", None), ("meshik", "weight_bounds", ["0", "1.5"], [0, 1.5]),
    ("export", "glb", "false", False), ("tracking", "field_of_view_deg", "30", 30),
    ("tracking", "field_of_view_deg", "auto", "auto"), ("meshes", "reference", "11", "11"),
])
def test_command_line_text_is_taken_as_the_number_the_schema_wants(defaults, section, key, text, value):
    # snakemake --config demo='{seconds: 11}' hands over the nested values as text
    config, schema = copy.deepcopy(defaults[0]), defaults[1]
    config[section][key] = text
    validate_config(config, schema)
    assert config[section][key] == value and type(config[section][key]) is type(value)


def test_text_that_is_no_number_is_still_refused(defaults):
    config, schema = copy.deepcopy(defaults[0]), defaults[1]
    config["demo"].update(seconds="eleven", seed="3")
    with pytest.raises(InputError, match=r"demo\.seconds: has the value 'eleven'"):
        validate_config(config, schema)


def test_snakemake_takes_a_number_given_on_the_command_line(repo_root, tmp_path):
    result = subprocess.run(["snakemake", "-s", str(repo_root / "Snakefile"), "--directory", str(tmp_path), "-n",
                             "--cores", "1", "--config", "demo={seconds: 11, held_out: 2}", "--quiet", "rules"],
                            capture_output=True, text=True, check=False)
    assert result.returncode == 0, result.stderr[-2000:]
    assert "demo_film_chunk" in result.stdout and not (tmp_path / "results").exists()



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
