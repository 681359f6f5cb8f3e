"""Process-wide set-up before any test module imports mujoco or renders."""

import v2f.sim  # noqa: F401  (chooses the headless GL backend, loads triton before any EGL display)
