"""What every stage shares: the user-error type, progress logging, the workflow settings, the 48 feature points,
and shared geometry."""
import os
import sys

# numba's threading layer for the parallel kernels (studio.render, mmm.warp), named rather than found: numba tries
# TBB first and takes whichever TBB a machine has, or warns that it is too old and falls back. GNU OpenMP (libgomp)
# is threadsafe and the layer numba ends on without TBB. NUMBA_THREADING_LAYER still chooses another.
THREADING_LAYER = os.environ.setdefault("NUMBA_THREADING_LAYER", "omp")
if "numba" in sys.modules:  # imported before talkmesh: it has read the environment already
    sys.modules["numba"].config.THREADING_LAYER = THREADING_LAYER
