"""Compiled kernels for the fast loops (torque 500 Hz, estimator 400 Hz, MPC build 100 Hz).

The kernels are plain Python functions over floats and NumPy arrays, written so that Numba
(``numba.njit``) can compile them; the same source is then both the readable reference and the
fast path.  ``jit(fn)`` returns the compiled function when Numba is importable and
``QUADTRACK_NO_JIT`` is not set, else ``fn`` itself — the results are the same either way
(``tests/test_jit_kernels.py`` compares the two), only the speed differs.

Why Numba and not a C extension: the controller loops are small dense linear algebra (3x3 legs,
18-state filter, a 10-step condensed QP) whose cost in Python is the interpreter's per-operation
overhead, not arithmetic.  Numba removes that overhead with a wheel on every platform MuJoCo has,
needs no compiler at install time, and caches the machine code (``cache=True``), so only the
first run on a machine (or after a kernel's source changed) pays the compilation.

The cache lives in ``$XDG_CACHE_HOME/quadtrack/numba/<digest>`` (``~/.cache`` by default), the
digest taken over the source of every module that defines kernels (or the records they take;
a module that only calls them is left out, so editing it keeps the cache).  Numba by itself re-checks only
the file of the function it loads, so a kernel that inlines one from another file (the torque
kernel calls ``swing.swing_point``) would keep stale machine code after that other file changed;
a new digest after any such change means a clean compile instead.  ``NUMBA_CACHE_DIR``, when set,
is used as it is.  Where the cache root cannot be written (a read-only home), the cache goes to a
folder of this user's in the temporary directory instead, with a warning — never beside the
package's sources (Numba's own fallback), which may be read-only or shared.
"""

from __future__ import annotations

import hashlib
import multiprocessing
import os
import sys
import tempfile
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

import numpy as np

F = TypeVar("F", bound=Callable)

#: Set ``QUADTRACK_NO_JIT=1`` to run the reference Python of every kernel (debugging, coverage).
DISABLED = os.environ.get("QUADTRACK_NO_JIT", "").strip() not in ("", "0")

try:
    import numba as _numba
except ImportError:  # the kernels still run, as plain Python
    _numba = None

ENABLED = _numba is not None and not DISABLED


def cache_dir() -> Path | None:
    """Where the compiled kernels are cached (module docstring); ``None`` leaves it to Numba (the
    user set ``NUMBA_CACHE_DIR``) or, when no folder can be written at all, turns caching off."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return None
    package = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for path in sorted(package.rglob("*.py")):
        text = path.read_bytes()
        if _defines_kernels(text):
            digest.update(path.relative_to(package).as_posix().encode() + b"\0" + text)
    root = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "quadtrack" / "numba"
    key = digest.hexdigest()[:16]
    if _writable(root / key):
        return root / key
    uid = os.getuid() if hasattr(os, "getuid") else os.getpid()
    fallback = Path(tempfile.gettempdir()) / f"quadtrack-numba-{uid}" / key
    if _writable(fallback):
        warnings.warn(f"quadtrack: cannot write the compiled-kernel cache under {root}; caching in {fallback} "
                      "instead (set XDG_CACHE_HOME or NUMBA_CACHE_DIR to a writable folder to keep it)",
                      stacklevel=2)
        return fallback
    warnings.warn(f"quadtrack: no writable folder for the compiled-kernel cache ({root}, {fallback}); every run "
                  "compiles the kernels again", stacklevel=2)
    return None


def _defines_kernels(source: bytes) -> bool:
    """Whether a module's source defines kernels or the parameter records they take (a module
    that only calls kernels, such as the runner, can change without recompiling them)."""
    return any(line.lstrip().startswith(b"@jit") or b"= jit(" in line
               or (line.startswith(b"class ") and b"(NamedTuple)" in line)  # a record a kernel may take
               for line in source.splitlines())


def _writable(folder: Path) -> bool:
    """Whether ``folder`` exists or can be made, and a file can be created in it."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError:
        return False
    return True


def cache_is_empty(folder: str | Path | None) -> bool:
    """Whether the cache folder holds no compiled kernel (no Numba index file)."""
    return folder is not None and not any(Path(folder).rglob("*.nbi"))


#: whether compiled kernels are cached on disk (off only when no folder at all can be written)
CACHING = True
if ENABLED:
    _dir = cache_dir()
    if _dir is not None:
        _numba.config.CACHE_DIR = str(_dir)
    elif not os.environ.get("NUMBA_CACHE_DIR"):
        CACHING = False

#: whether this process started with an empty kernel cache (a machine's first run, or the first
#: after a kernel's source changed: a new digest, an empty folder), before it compiled anything
COLD_START = ENABLED and CACHING and cache_is_empty(_numba.config.CACHE_DIR or None)


def usable_cpus() -> int:
    """CPUs this process may run on (its affinity where the platform tells it)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def compile_aside(warm: Callable[[], object]) -> Callable[[], None]:
    """In a process that started with an empty cache (``COLD_START``), run ``warm`` (calls that
    compile some kernels) in a forked process while this one goes on compiling the others, so
    that a first run compiles on two cores.

    Returns the function to call before this process makes those calls itself: it waits for the
    child, whose machine code is then in the shared cache, so the calls load it instead of
    compiling (the same code either way: Numba compiles the same source for the same types).
    The child's results are thrown away; if it fails, this process simply compiles the kernels
    itself.  Otherwise (a warm cache, one CPU, not Linux (fork is unsafe on macOS, absent on
    Windows), no caching) it does nothing."""
    if not COLD_START or not sys.platform.startswith("linux") or usable_cpus() < 2:
        return lambda: None
    sys.stdout.flush()  # the child flushes its copy of the buffers as it exits
    sys.stderr.flush()
    child = multiprocessing.get_context("fork").Process(target=warm, name="quadtrack-compile", daemon=True)
    child.start()
    return child.join


def jit(fn: F) -> F:
    """``numba.njit(cache=True)(fn)`` when available, else ``fn``.  ``fn.py_func`` (Numba) or
    ``reference(fn)`` gives the Python original."""
    if not ENABLED:
        return fn
    return _numba.njit(cache=CACHING, nogil=True)(fn)


def reference(fn: Callable) -> Callable:
    """The Python original of a kernel made by :func:`jit` (the function itself when not compiled)."""
    return getattr(fn, "py_func", fn)


@jit
def all_finite(x):
    """Whether every entry of the vector ``x`` is finite (the hot loops' fault check: a compiled
    loop costs a third of NumPy's ``isfinite(x).all()`` at these sizes)."""
    for i in range(x.size):
        if not np.isfinite(x[i]):
            return False
    return True


@jit
def clip_into(out, index, x, limit):
    """``out[index] = clip(x, -limit, limit)`` (a NaN stays NaN, as with ``np.clip``): the actuator
    commands, written in place at the torque rate."""
    for i in range(x.shape[0]):
        v = x[i]
        if v > limit[i]:
            v = limit[i]
        elif v < -limit[i]:
            v = -limit[i]
        out[index[i]] = v
