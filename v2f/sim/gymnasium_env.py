"""The damage-aware grasp as a native Gymnasium environment, `v2f/DateGrasp-v0`.

The same task and physics as the dm_env suite (`v2f.sim.suite`): one fruit per episode, 7 actions in [-1, 1] (six
joint speeds, then the POS request), a reward in [0, 1]. An episode is *terminated* when the fruit is damaged or
falls and *truncated* at the task's time limit. `reset(seed=N)` restarts the fruit stream and the observation noise
from N, so the same seed gives the same episode.

Importing this module registers the id; without an import, name the module in the id as Gymnasium allows:
`gymnasium.make("v2f.sim.gymnasium_env:v2f/DateGrasp-v0")`. (Gymnasium 1.x has no plugin entry points, and
registering from `import v2f` would load Gymnasium into every CLI call.)
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium
import numpy as np
from gymnasium import spaces

from v2f.sim.config import SceneConfig
from v2f.sim.scene import CAMERAS
from v2f.sim.suite import GraspTaskConfig, load

ENV_ID = "v2f/DateGrasp-v0"


def _space(spec) -> spaces.Box:
    """The Box of a bounded dm_env array spec (the task's observation bounds)."""
    return spaces.Box(
        np.broadcast_to(spec.minimum, spec.shape), np.broadcast_to(spec.maximum, spec.shape), spec.shape, spec.dtype
    )


class DateGraspEnv(gymnasium.Env):
    """Lift a date off the pick stand without pressing it to bioyield (see `v2f.sim.suite.DamageAwareGrasp`)."""

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(
        self,
        task: GraspTaskConfig | None = None,
        scene: SceneConfig | None = None,
        render_mode: str | None = None,
        render_size: tuple[int, int] = (240, 320),
    ) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        self.render_size = render_size
        self._env = load(task, scene, seed=0)
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self._env.control_timestep())}
        action = self._env.action_spec()
        self.action_space = spaces.Box(float(action.minimum), float(action.maximum), action.shape, np.float32)
        self.observation_space = spaces.Dict(
            {name: _space(spec) for name, spec in self._env.observation_spec().items()}
        )

    @property
    def task(self):
        return self._env.task

    @property
    def physics(self):
        return self._env.physics

    def _observation(self, timestep) -> dict[str, np.ndarray]:
        return {
            name: np.asarray(value, self.observation_space[name].dtype) for name, value in timestep.observation.items()
        }

    def _info(self) -> dict[str, Any]:
        return {"fruit": self.task.fruit.to_json(), "failure": self.task.failure(self.physics)}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        if seed is not None:
            # The task's own stream (fruits, then observation noise) restarts from the seed, as dm_control seeds it.
            self.task._random = np.random.RandomState(seed)
        timestep = self._env.reset()
        return self._observation(timestep), self._info()

    def step(self, action):
        timestep = self._env.step(np.asarray(action, dtype=np.float64))
        terminated = bool(timestep.last() and timestep.discount == 0.0)
        truncated = bool(timestep.last() and not terminated)
        return self._observation(timestep), float(timestep.reward), terminated, truncated, self._info()

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        height, width = self.render_size
        return self.physics.render(height, width, camera_id=CAMERAS[0])

    def close(self) -> None:
        self.physics.free()


if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point=DateGraspEnv)
