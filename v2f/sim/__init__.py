"""The digital twin: MuJoCo scene (UR10e, Robotiq 2F-85, load cell, table, stand, ZED-like stereo pair, a date).

Importing this package chooses the OpenGL backend before anything imports mujoco: EGL when there is no display
(Mesa's llvmpipe renders on the CPU), the user's MUJOCO_GL when set.
"""

from __future__ import annotations

import importlib
import importlib.util
import os

from v2f.errors import InputError

GL_BACKENDS = ("egl", "osmesa", "glfw")  # what mujoco's Python bindings accept in MUJOCO_GL


def _choose_gl_backend() -> None:
    chosen = os.environ.get("MUJOCO_GL")
    if chosen is not None and chosen.lower() not in GL_BACKENDS:
        raise InputError(f"MUJOCO_GL: {chosen!r} is not one of {', '.join(GL_BACKENDS)} (unset, the twin uses egl)")
    if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        os.environ["MUJOCO_GL"] = "egl"
        os.environ.setdefault("PYOPENGL_PLATFORM", "egl")


def _load_triton_before_gl() -> None:
    """Triton bundles its own LLVM: loaded after Mesa's (any EGL display, dm_control's opens one on import) it crashes
    the process. Torch loads it lazily (the first optimizer, torchvision), so load it first where it is installed."""
    if importlib.util.find_spec("triton") is not None:
        importlib.import_module("triton._C.libtriton")


_choose_gl_backend()
_load_triton_before_gl()
