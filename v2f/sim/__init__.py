"""The digital twin: MuJoCo scene (UR10e, Robotiq 2F-85, load cell, table, stand, ZED-like stereo pair, a date).

Importing this package chooses the OpenGL backend before anything imports mujoco: EGL when there is no display
(Mesa's llvmpipe renders on the CPU), the user's MUJOCO_GL when set.
"""

from __future__ import annotations

import os


def _choose_gl_backend() -> None:
    if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        os.environ["MUJOCO_GL"] = "egl"
        os.environ.setdefault("PYOPENGL_PLATFORM", "egl")


_choose_gl_backend()
