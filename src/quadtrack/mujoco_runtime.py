"""Import MuJoCo with a headless OpenGL default (the one place that does).

``MUJOCO_GL`` must be set before ``mujoco`` is first imported; EGL renders offscreen without a
display.  A user's own setting (``osmesa``, ``glfw``) is left alone.  Importing this module sets
the default, so ``import quadtrack.sim.mujoco_world`` before ``import mujoco`` is enough.
"""

from __future__ import annotations

import importlib
import os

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
    """The ``mujoco`` module, rendering headless (EGL) unless the environment says otherwise."""
    import mujoco

    _use_egl_if_mujoco_was_imported_without_a_backend(mujoco)
    return mujoco
