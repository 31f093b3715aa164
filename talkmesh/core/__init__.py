"""What every stage shares: the user-error type, progress logging, the workflow settings, the 48 feature points,
and shared geometry."""
import ctypes
import os
import sys

# numba's threading layer for the parallel kernels (studio.render, mmm.warp), named rather than found: numba tries
# TBB first and takes whichever TBB a machine has, or warns that it is too old and falls back. GNU OpenMP (libgomp)
# is threadsafe and the layer numba ends on without TBB. NUMBA_THREADING_LAYER still chooses another.
# numba's own workqueue where a machine has no libgomp (it runs the same static chunks).


def _has_gnu_openmp():
    try:
        ctypes.CDLL("libgomp.so.1")
    except OSError:
        return False
    return True


THREADING_LAYER = os.environ.get("NUMBA_THREADING_LAYER") or ("omp" if _has_gnu_openmp() else "workqueue")
os.environ["NUMBA_THREADING_LAYER"] = THREADING_LAYER
if "numba" in sys.modules:  # imported before talkmesh: it has read the environment already
    sys.modules["numba"].config.THREADING_LAYER = THREADING_LAYER
