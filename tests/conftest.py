"""Choose the headless GL backend before any test module imports mujoco."""

import v2f.sim  # noqa: F401
