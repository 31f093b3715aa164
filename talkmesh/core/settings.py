"""The workflow configuration: validated against its JSON Schema (messages that name the key), and one typed,
frozen settings object per section the library takes (`TrajectorySettings`, `MeshikSettings`).

``config.yaml`` and ``workflow/schemas/config.schema.yaml`` document the defaults; the dataclasses repeat them so
the library runs without a config, and ``tests/test_config.py`` fails when the three drift apart.
"""
import dataclasses
import re
from pathlib import Path

import yaml

from talkmesh.core.errors import InputError
from talkmesh.core.features import point_factors


def load_schema(path):
    with open(path, encoding="utf-8") as stream:
        return yaml.safe_load(stream)


def validate_config(config, schema_path):
    """Raise InputError naming the first wrong key (as a dotted path) unless ``config`` fits the schema.

    Values given on the command line come as text (``--config demo='{seconds: 11}'``: Snakemake reads the nested
    YAML with all scalars as strings); where the schema takes no text but the text read as YAML fits it, ``config``
    is changed in place to hold the value (``11``, ``0.5``, ``true``, ``null``).

    Parameters
    ----------
    config : dict
        The merged configuration (config.yaml plus --configfile and --config overrides).
    schema_path : str or Path
        The JSON Schema (YAML) to check against.
    """
    import jsonschema  # validation only: the settings objects stay light to import

    schema = load_schema(schema_path)
    for key, value in list(config.items()):
        if key in schema.get("properties", {}):
            config[key] = _typed(value, schema["properties"][key])
    validator = jsonschema.Draft202012Validator(schema)
    errors = sorted(validator.iter_errors(config), key=lambda error: (len(error.path), list(map(str, error.path))))
    if not errors:
        _check_point_weights(config)
        return
    error = errors[0]
    key = ".".join(str(part) for part in error.path) or "(top level)"
    if error.validator == "additionalProperties":
        allowed = sorted(error.schema.get("properties", {}))
        unknown = sorted(set(error.instance) - set(allowed))
        where = key if error.path else "config"
        raise InputError(f"config key {where}.{unknown[0]}" if error.path else f"config key {unknown[0]}",
                         "is not a known setting", f"use one of: {', '.join(allowed)} (see config.yaml)")
    if "propertyNames" in error.schema_path:
        raise InputError(f"config key {key}", f"has the name {error.instance!r}, which cannot be used: each name "
                         "becomes a folder under results/, so it holds only letters, digits, '_', '.' and '-' and "
                         "starts with a letter or digit (no '/', no '..', no absolute path)",
                         f"rename it, for example to {_safe_name(error.instance)!r}")
    if error.validator == "required":
        raise InputError(f"config key {key}", error.message, "add it (see config.yaml for the defaults)")
    raise InputError(f"config key {key}", f"has the value {error.instance!r}: {error.message}",
                     f"give a value that fits {Path(schema_path).name} (see config.yaml for an example)")


def _typed(value, schema):
    """``value`` with the strings that ``schema`` refuses, but takes once read as YAML, read so (a copy where any
    changed); a value that fits, or that reading does not make fit, is returned unchanged."""
    import jsonschema

    if jsonschema.Draft202012Validator(schema).is_valid(value):
        return value
    for alternative in schema.get("oneOf", []) + schema.get("anyOf", []):
        typed = _typed(value, alternative)
        if typed is not value and jsonschema.Draft202012Validator(schema).is_valid(typed):
            return typed
    if isinstance(value, dict):
        properties, others = schema.get("properties", {}), schema.get("additionalProperties")
        typed = {key: _typed(item, properties.get(key, others if isinstance(others, dict) else {}))
                 for key, item in value.items()}
        return typed if any(typed[key] is not value[key] for key in value) else value
    if isinstance(value, list) and isinstance(schema.get("items"), dict):
        typed = [_typed(item, schema["items"]) for item in value]
        return typed if any(new is not old for new, old in zip(typed, value)) else value
    if isinstance(value, str):
        try:
            read = yaml.safe_load(value)
            read = float(read) if isinstance(read, str) else read  # 1e-2: YAML 1.1 wants 1.0e-2
        except (yaml.YAMLError, ValueError):
            return value
        if not isinstance(read, str) and jsonschema.Draft202012Validator(schema).is_valid(read):
            return read
    return value


@dataclasses.dataclass(frozen=True)
class TrajectorySettings:
    """The ``mmm.trajectory`` section: phone targets to trajectories (`talkmesh.mmm.synthesis.train`; each key is
    documented in config.yaml). Its defaults are the workflow's."""

    order: int = 2
    core_fraction: float = 0.34
    prior_frames: float = 5
    closure_weight: float = 6
    per_dimension_smoothness: bool = True
    train_variances: bool = True
    hold_closure_variances: bool = True
    hold_closed_lips: bool = True
    iterations: int = 100
    variance_pull: float = 0.01
    means_pull: float | None = None
    # a model of talkmesh.mmm.phone_window.MODELS, "auto", or a list to choose among
    model: str | list = dataclasses.field(
        default_factory=lambda: ["phonemes", "phone_window", "dominance", "dominance_window"])
    window_s: float = 0.36
    remove_take_means: bool = True
    audio_window_s: float | None = 0.08

    # keys of the config section that are not settings of this object
    OTHER_KEYS = ()

    @classmethod
    def from_config(cls, config):
        """The settings of a validated configuration."""
        return cls(**config["mmm"]["trajectory"])


def _speech_point_weights():
    """The speech handles freed by default: the jaw line and chin, which the synthesized face video tracks
    poorly, and the inner lip corners, out of sight where the lips meet."""
    return {name: 0 for name in ("right_cheek", "right_jaw_upper", "right_jaw", "right_chin", "chin", "left_chin",
                                 "left_jaw", "left_jaw_upper", "left_cheek", "lip_inner_right_corner",
                                 "lip_inner_left_corner")}


@dataclasses.dataclass(frozen=True)
class MeshikSettings:
    """The ``meshik`` section's solver settings for one kind of input: keyword arguments of
    :func:`talkmesh.meshik.animate.animate` (each key documented in config.yaml). Its defaults are the workflow's
    for speech; :meth:`from_config` applies the ``drive`` and ``corpus`` overrides."""

    space: str = "linear"
    constraint_weight: float | None = 0.01
    weight_bounds: list | None = None
    depth: str = "blend"
    smoothing: float = 0.0
    point_weights: dict | None = dataclasses.field(default_factory=_speech_point_weights)

    # keys of the config section that are not settings of this object: where speech meshes come from, and the
    # overrides of drive videos and of the corpus animation
    OTHER_KEYS = ("speech_from", "speech_trajectory", "drive", "corpus")

    @classmethod
    def from_config(cls, config, kind):
        """The settings for ``kind`` ("speech", "drive" or "corpus") of a validated configuration: drive videos
        take the section's ``drive`` overrides, the corpus video's own animation those and then its ``corpus``
        overrides."""
        section = config["meshik"]
        settings = {field.name: section[field.name] for field in dataclasses.fields(cls) if field.name in section}
        if kind in ("drive", "corpus"):
            settings.update(section.get("drive") or {})
        if kind == "corpus":
            settings.update(section.get("corpus") or {})
        return cls(**settings)

    def as_arguments(self):
        """The settings as a dict of :func:`talkmesh.meshik.animate.animate` keyword arguments."""
        return {field.name: getattr(self, field.name) for field in dataclasses.fields(self)}


# the config sections the library takes as settings objects, by their dotted key
SECTIONS = {"mmm.trajectory": TrajectorySettings, "meshik": MeshikSettings}


def meshik_settings(config, kind):
    """The meshik section's solver settings for one kind of input ("speech", "drive" or "corpus"), as
    :func:`talkmesh.meshik.animate.animate` keyword arguments (a rule's ``params:``): :meth:`MeshikSettings.from_config`."""
    return MeshikSettings.from_config(config, kind).as_arguments()


def _check_point_weights(config):
    """Point names and factors of each kind's ``point_weights``, and the soft handles they need."""
    for kind, blocks in (("speech", ()), ("drive", ("drive",)), ("corpus", ("drive", "corpus"))):
        settings = meshik_settings(config, kind)
        # the block the point weights came from: the last override holding them, else the section itself
        source = [block for block in blocks if "point_weights" in (config["meshik"].get(block) or {})]
        key = f"config key meshik.{source[-1] + '.' if source else ''}point_weights"
        if point_factors(settings.get("point_weights"), key) is not None and settings.get("constraint_weight") is None:
            raise InputError(key, f"needs soft handles, and the {kind} constraint_weight is null",
                             "set meshik.constraint_weight (or meshik.drive.constraint_weight, "
                             "meshik.corpus.constraint_weight) to a number such as 0.3, or leave point_weights empty")


def _safe_name(name):
    """A usable name close to ``name``: its last path part, other characters replaced by '_'."""
    cleaned = re.sub(r"[^A-Za-z0-9_.-]", "_", str(name).replace("\\", "/").rstrip("/").split("/")[-1])
    cleaned = cleaned.lstrip("._-")
    return cleaned or "name1"
