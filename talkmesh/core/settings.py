"""Validating the workflow configuration against its JSON Schema, with messages that name the key."""
import re
from pathlib import Path

import jsonschema
import yaml

from talkmesh.core.errors import InputError
from talkmesh.core.features import point_factors


def load_schema(path):
    with open(path, encoding="utf-8") as stream:
        return yaml.safe_load(stream)


def validate_config(config, schema_path):
    """Raise InputError naming the first wrong key (as a dotted path) unless ``config`` fits the schema.

    Parameters
    ----------
    config : dict
        The merged configuration (config.yaml plus --configfile and --config overrides).
    schema_path : str or Path
        The JSON Schema (YAML) to check against.
    """
    schema = load_schema(schema_path)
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


def meshik_settings(config, kind):
    """The meshik section's solver settings for one kind of input ("speech", "drive" or "corpus"): drive videos
    take its ``drive`` overrides, the corpus video's own animation those and then its ``corpus`` overrides. A dict
    of :func:`talkmesh.meshik.animate` keyword arguments."""
    section = config["meshik"]
    settings = {key: value for key, value in section.items() if key not in ("drive", "corpus", "speech_from")}
    if kind in ("drive", "corpus"):
        settings.update(section.get("drive") or {})
    if kind == "corpus":
        settings.update(section.get("corpus") or {})
    return settings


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
