"""Import MuJoCo with a headless OpenGL default (the one place that does).

``MUJOCO_GL`` must be set before ``mujoco`` is first imported; EGL renders offscreen without a
display.  A user's own setting (``osmesa``, ``glfw``) is left alone.  Importing this module sets
the default, so ``import quadtrack.sim.mujoco_world`` before ``import mujoco`` is enough.

A run that renders (image features, a video, a recording) calls :func:`require_renderer` before
its clock starts: a ``MUJOCO_GL`` that cannot render here (no display for ``glx``/``glfw``, no
OSMesa library, an unknown name) is then a :class:`~quadtrack.errors.ConfigError` naming the
setting and the backends that do work on this machine, instead of a renderer that fails inside
the servo tick and turns the run into a safe stop that still reports ``status: complete``.
"""

from __future__ import annotations

import importlib
import os
import subprocess
import sys
import warnings

from quadtrack.errors import ConfigError

os.environ.setdefault("MUJOCO_GL", "egl")


def _use_egl_if_mujoco_was_imported_without_a_backend(mujoco) -> None:
    # MuJoCo picks its GL backend when it is first imported.  If that import came earlier, without
    # MUJOCO_GL and without a display, its GLFW default cannot render; EGL can, provided the switch
    # happens before the first Renderer (a failed GLFW attempt cannot be recovered in-process).
    if os.environ.get("DISPLAY"):
        return
    for name in ("mujoco.rendering.classic.gl_context", "mujoco.gl_context"):
        try:
            gl_context = importlib.import_module(name)
        except ImportError:
            continue
        if getattr(gl_context, "_MUJOCO_GL", None) == "":
            try:
                from mujoco.egl import GLContext
            except ImportError:
                return
            gl_context.GLContext = GLContext
        return


def import_mujoco():
    """The ``mujoco`` module, rendering headless (EGL) unless the environment says otherwise; a
    ``MUJOCO_GL`` that MuJoCo does not know is a :class:`ConfigError` (MuJoCo raises on import)."""
    try:
        import mujoco
    except RuntimeError as exc:
        if "MUJOCO_GL" not in str(exc):
            raise
        raise ConfigError(f"MUJOCO_GL={os.environ.get('MUJOCO_GL', '')!r} is not a renderer MuJoCo knows; "
                          f"{_works_here()}") from None
    _use_egl_if_mujoco_was_imported_without_a_backend(mujoco)
    return mujoco


#: The offscreen and windowed backends tried when the configured one cannot render.
BACKENDS = ("egl", "osmesa", "glfw")
#: How long (s) one backend's trial render in a child process may take.
PROBE_TIMEOUT_S = 60.0
#: A child process's trial render (a failed backend cannot be swapped for another in one process).
_PROBE = "import sys; from quadtrack.mujoco_runtime import render_problem; sys.exit(render_problem() is not None)"
#: The outcome of the in-process check, per MUJOCO_GL value (it is checked once per process).
_checked: dict[str, str | None] = {}


def render_problem() -> str | None:
    """Render a tiny scene in this process with the configured ``MUJOCO_GL``: None if it works,
    else what went wrong, in one line."""
    gl = os.environ.get("MUJOCO_GL", "")
    if gl not in _checked:
        # GLFW reports its failures (no DISPLAY) as Python warnings: kept for the message, not printed
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                mujoco = import_mujoco()
                model = mujoco.MjModel.from_xml_string("<mujoco><worldbody><geom size='0.1'/></worldbody></mujoco>")
                renderer = mujoco.Renderer(model, height=16, width=16)
                renderer.update_scene(mujoco.MjData(model))
                renderer.render()
                renderer.close()
                _checked[gl] = None
            except ConfigError as exc:
                _checked[gl] = str(exc)
            except Exception as exc:  # FatalError, a missing library (PyOpenGL's NullFunctionError), ...
                first = str(caught[0].message) if caught else f"{type(exc).__name__}: {exc}"
                _checked[gl] = " ".join(first.split())[:120]
    return _checked[gl]


def backend_works(backend: str) -> bool:
    """Whether MuJoCo renders a tiny scene with ``MUJOCO_GL=backend``, tried in a child process."""
    # without PYOPENGL_PLATFORM: MuJoCo's own backend modules set it (to their backend) in this process
    env = {k: v for k, v in os.environ.items() if k != "PYOPENGL_PLATFORM"} | {"MUJOCO_GL": backend}
    try:
        done = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True,
                              timeout=PROBE_TIMEOUT_S, check=False)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return done.returncode == 0


def working_backends() -> list[str]:
    """The :data:`BACKENDS` that render on this machine."""
    return [b for b in BACKENDS if backend_works(b)]


def _works_here() -> str:
    works = working_backends()
    if works:
        return "allowed: " + " or ".join(f"MUJOCO_GL={b}" for b in works) + " (works here)"
    return (f"no renderer works here (tried {', '.join(BACKENDS)}); allowed: a run that does not render "
            "(--features ground-truth, no --video or --record)")


def require_renderer(why: str) -> None:
    """Raise :class:`ConfigError` unless the configured ``MUJOCO_GL`` renders here; ``why`` names
    what needs the images ("image features")."""
    problem = render_problem()
    if problem is None:
        return
    gl = os.environ.get("MUJOCO_GL", "")
    if problem.startswith("MUJOCO_GL="):  # not a backend at all: already says what works
        raise ConfigError(problem)
    raise ConfigError(f"MUJOCO_GL={gl} cannot render here ({problem}), needed by {why}; {_works_here()}")
