"""The digital twin: MuJoCo scene (UR10e, Robotiq 2F-85, load cell, table, stand, ZED-like stereo pair, a date).

Importing this package chooses the OpenGL backend before anything imports mujoco: EGL when there is no display
(Mesa's llvmpipe renders on the CPU), the user's MUJOCO_GL when set.
"""

from __future__ import annotations

import importlib
import importlib.util
import os


def _choose_gl_backend() -> None:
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
