"""Small result files written atomically: JSON, UTF-8 text and numpy archives.

Numpy archives are written reproducibly (the same arrays give the same bytes: every member carries one fixed
zip timestamp, where ``np.savez`` stamps the time of writing) and read back checked (`read_npz`: a truncated
or damaged archive is an `InputError` that names the file and marks it stale, where ``np.load`` fails
with a zip error or, for a damaged member read in part, not at all).
"""
import json
import zipfile

import numpy as np

from talkmesh.core.errors import InputError
from talkmesh.io.atomic import atomic_path

# The earliest time a zip entry can carry: fixed, so an archive's bytes depend on its arrays only.
_ZIP_EPOCH = (1980, 1, 1, 0, 0, 0)


def write_json(path, value):
    with atomic_path(path) as temporary:
        temporary.write_text(json.dumps(value, indent=1) + "\n")


def write_text(path, text):
    with atomic_path(path) as temporary:
        temporary.write_text(text, encoding="utf-8")


def write_npz(path, arrays):
    """Arrays as an uncompressed .npz (fast to read a single key from), atomically and reproducibly.

    Parameters
    ----------
    path : str or Path
    arrays : dict of str to array_like
        Written in the order given; object arrays are refused, as ``np.load`` refuses them by default.
    """
    with atomic_path(path) as temporary, zipfile.ZipFile(temporary, "w", zipfile.ZIP_STORED) as archive:
        for name, value in arrays.items():
            member = zipfile.ZipInfo(f"{name}.npy", date_time=_ZIP_EPOCH)
            member.external_attr = 0o644 << 16
            with archive.open(member, "w", force_zip64=True) as stream:
                np.lib.format.write_array(stream, np.asanyarray(value), allow_pickle=False)


def read_npz(path, producer=None, keys=None):
    """All (or some) arrays of an .npz, each member's CRC checked.

    Parameters
    ----------
    path : str or Path
    producer : str, optional
        What to do when the file is bad, for the message, for example ``"rebuild the morphable model"``;
        the error marks the file stale (`InputError.stale`), so the workflow layer adds the rule to rerun.
    keys : sequence of str, optional
        The arrays to read (all by default); a missing one is an error too.

    Returns
    -------
    dict of str to ndarray

    Raises
    ------
    InputError
        If the file is missing, not a numpy archive, truncated, corrupt, or lacks a key.
    """
    fix = producer or "delete the file and rebuild it"
    try:
        with np.load(path, allow_pickle=False) as archive:
            missing = [key for key in keys or () if key not in archive.files]
            if missing:
                raise InputError(path, f"has no array {missing[0]!r} (it has {', '.join(archive.files)})", fix,
                                 stale=path)
            # reading a member whole makes zipfile check its CRC-32
            return {key: archive[key] for key in (keys or archive.files)}
    except InputError:
        raise
    except FileNotFoundError:
        raise InputError(path, "does not exist", fix, stale=path) from None
    except (zipfile.BadZipFile, OSError, ValueError, EOFError, KeyError) as error:
        raise InputError(path, f"is truncated or corrupt ({type(error).__name__}: {error})", fix,
                         stale=path) from None
