"""Import MuJoCo with a headless OpenGL default (the one place that does).

``MUJOCO_GL`` must be set before ``mujoco`` is first imported; EGL renders offscreen without a
display.  A user's own setting (``osmesa``, ``glfw``) is left alone.
"""

from __future__ import annotations

import os


def import_mujoco():
    """The ``mujoco`` module, with ``MUJOCO_GL=egl`` unless the environment says otherwise."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    import mujoco

    return mujoco
