"""Validating the workflow configuration against its JSON Schema, with messages that name the key."""
from pathlib import Path

import jsonschema
import yaml

from talkmesh.errors import InputError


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
        return
    error = errors[0]
    key = ".".join(str(part) for part in error.path) or "(top level)"
    if error.validator == "additionalProperties":
        allowed = sorted(error.schema.get("properties", {}))
        unknown = sorted(set(error.instance) - set(allowed))
        where = key if error.path else "config"
        raise InputError(f"config key {where}.{unknown[0]}" if error.path else f"config key {unknown[0]}",
                         "is not a known setting", f"use one of: {', '.join(allowed)} (see config.yaml)")
    if error.validator == "required":
        raise InputError(f"config key {key}", error.message, "add it (see config.yaml for the defaults)")
    raise InputError(f"config key {key}", f"has the value {error.instance!r}: {error.message}",
                     f"give a value that fits {Path(schema_path).name} (see config.yaml for an example)")
