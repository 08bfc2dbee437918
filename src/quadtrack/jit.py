"""Compiled kernels for the fast loops (torque 500 Hz, estimator 400 Hz, MPC build 100 Hz).

The kernels are plain Python functions over floats and NumPy arrays, written so that Numba
(``numba.njit``) can compile them; the same source is then both the readable reference and the
fast path.  ``jit(fn)`` returns the compiled function when Numba is importable and
``QUADTRACK_NO_JIT`` is not set, else ``fn`` itself — the results are the same either way
(``tests/test_jit_kernels.py`` compares the two), only the speed differs.

Why Numba and not a C extension: the controller loops are small dense linear algebra (3x3 legs,
18-state filter, a 10-step condensed QP) whose cost in Python is the interpreter's per-operation
overhead, not arithmetic.  Numba removes that overhead with a wheel on every platform MuJoCo has,
needs no compiler at install time, and caches the machine code next to the source
(``cache=True``), so only the first run on a machine pays the compilation (a few seconds).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import TypeVar

F = TypeVar("F", bound=Callable)

#: Set ``QUADTRACK_NO_JIT=1`` to run the reference Python of every kernel (debugging, coverage).
DISABLED = os.environ.get("QUADTRACK_NO_JIT", "").strip() not in ("", "0")

try:
    import numba as _numba
except ImportError:  # the kernels still run, as plain Python
    _numba = None

ENABLED = _numba is not None and not DISABLED


def jit(fn: F) -> F:
    """``numba.njit(cache=True)(fn)`` when available, else ``fn``.  ``fn.py_func`` (Numba) or
    ``reference(fn)`` gives the Python original."""
    if not ENABLED:
        return fn
    return _numba.njit(cache=True, nogil=True)(fn)


def reference(fn: Callable) -> Callable:
    """The Python original of a kernel made by :func:`jit` (the function itself when not compiled)."""
    return getattr(fn, "py_func", fn)
