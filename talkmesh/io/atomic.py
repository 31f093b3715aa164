"""Write files so that a crash never leaves a half-written file under the final name.

A write that fails because the disk is full or the folder cannot be written to raises
:class:`talkmesh.core.errors.InputError` naming the file and what to do, instead of a bare ``OSError``.
"""
import contextlib
import errno
import os
import shutil
import tempfile
from pathlib import Path

from talkmesh.core.errors import InputError

_DISK_FULL = {errno.ENOSPC, errno.EDQUOT, errno.EFBIG}
_NOT_WRITABLE = {errno.EROFS, errno.EACCES, errno.EPERM}


@contextlib.contextmanager
def atomic_path(path):
    """Yield a temporary path beside ``path``; on success rename it to ``path``, on failure remove it.

    The temporary name keeps the suffix of ``path``, so writers that pick a format from the suffix work.

    Raises
    ------
    InputError
        If the disk is full or the folder is not writable (the temporary file is removed first).
    """
    path = Path(path)
    temporary = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        handle, temporary = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix or ".tmp", dir=path.parent)
        os.close(handle)
        yield Path(temporary)
        os.chmod(temporary, 0o666 & ~_umask())  # mkstemp makes files private; finished files get the usual mode
        os.replace(temporary, path)
    except BaseException as error:
        if temporary is not None:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(temporary)
        write_error = as_write_error(path, error)
        if write_error is not None:
            raise write_error from error
        raise


def as_write_error(path, error):
    """The InputError for an OSError that a user fixes with disk space or permissions, else None."""
    if not isinstance(error, OSError) or error.errno not in _DISK_FULL | _NOT_WRITABLE:
        return None
    folder = _existing_parent(Path(path).parent)
    if error.errno in _DISK_FULL:
        free_mb = shutil.disk_usage(folder).free / 2 ** 20
        return InputError(path, f"cannot be written: the disk is full ({error.strerror}; {free_mb:.0f} MB free "
                                f"in {folder})", f"free space on the disk that holds {folder}, or run in a "
                                                 "--directory on a larger disk, then run snakemake again")
    return InputError(path, f"cannot be written: {error.strerror} in {folder}",
                      f"make {folder} writable, or run in a --directory you can write to")


def check_writable(folder):
    """Raise InputError unless a file can be created in ``folder`` (which is made if missing).

    Parameters
    ----------
    folder : str or Path
    """
    folder = Path(folder).absolute()
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as error:
        problem = "the disk is full" if error.errno in _DISK_FULL else error.strerror or str(error)
        raise InputError(folder, f"cannot be written to ({problem})",
                         "make it writable (or free space on its disk), or run in a --directory you can "
                         "write to") from None


def _existing_parent(folder):
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    return folder


def _umask():
    mask = os.umask(0)
    os.umask(mask)
    return mask
