"""Process-wide set-up before any test module imports mujoco or renders."""

import importlib.util

import v2f.sim  # noqa: F401  (chooses the headless GL backend)

# torchvision pulls in triton, whose import crashes once an EGL context exists: load it first when installed.
if importlib.util.find_spec("torchvision") is not None:
    import torchvision  # noqa: F401
