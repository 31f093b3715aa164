"""Small result files written atomically: JSON, UTF-8 text and numpy archives."""
import json

import numpy as np

from talkmesh.io.atomic import atomic_path


def write_json(path, value):
    with atomic_path(path) as temporary:
        temporary.write_text(json.dumps(value, indent=1) + "\n")


def write_text(path, text):
    with atomic_path(path) as temporary:
        temporary.write_text(text, encoding="utf-8")


def write_npz(path, arrays):
    """Arrays as an uncompressed .npz (fast to read a single key from)."""
    with atomic_path(path) as temporary, open(temporary, "wb") as stream:
        np.savez(stream, **arrays)
