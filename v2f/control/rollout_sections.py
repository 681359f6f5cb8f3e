"""The settings of `v2f sim rollout`: the [task], [scene] and [envelope] sections, validated."""

from __future__ import annotations

from pathlib import Path


def rollout_sections(toml: Path | None, overrides: list[str]) -> dict:
    """The sections from their defaults, the TOML file and `section.key=value` overrides. The defaults set a pad
    friction of `PAD_FRICTION` in the twin and the same coefficient in the envelope's Coulomb minimum, so the two
    agree."""
    from v2f.config import build_sections
    from v2f.model.setpoint import GraspEnvelopeConfig
    from v2f.robot.pads import PAD_FRICTION
    from v2f.sim.config import SceneConfig
    from v2f.sim.suite import GraspTaskConfig

    defaults = {
        "task": GraspTaskConfig(),
        "scene": SceneConfig(pad_friction=PAD_FRICTION),
        "envelope": GraspEnvelopeConfig(friction_coefficient=PAD_FRICTION),
    }
    return build_sections(defaults, toml, overrides)
