"""Run numpy's BLAS single-threaded for the real-time loops.

The loops' matrices are small (the MPC's QP is at most 120 x 120): OpenBLAS splits even such
products over threads, and on a loaded machine the threads' hand-off costs more than the arithmetic
(``docs/locomotion.md``), so a real-time controller pins its BLAS to one thread.  The
environment variable ``OPENBLAS_NUM_THREADS=1`` does this only before numpy loads; this module does
it at run time through OpenBLAS's own setter when numpy's bundled OpenBLAS exports one, and does
nothing otherwise.
"""

from __future__ import annotations

import ctypes
import glob
import os

_SETTERS = ("scipy_openblas_set_num_threads64_", "scipy_openblas_set_num_threads", "openblas_set_num_threads64_",
            "openblas_set_num_threads")


def limit_blas_threads(n: int = 1) -> bool:
    """Ask numpy's OpenBLAS to use ``n`` threads; True when a setter was found and called."""
    import numpy

    root = os.path.dirname(os.path.dirname(numpy.__file__))
    candidates = glob.glob(os.path.join(root, "numpy.libs", "*openblas*.so*"))
    candidates += glob.glob(os.path.join(root, "scipy_openblas*", "lib", "*openblas*.so*"))
    for path in candidates:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for name in _SETTERS:
            setter = getattr(lib, name, None)
            if setter is not None:
                setter(ctypes.c_int(n))
                return True
    return False
