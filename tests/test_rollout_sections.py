"""The settings of `v2f sim rollout` (control.rollout_sections)."""

import pytest

from v2f.control.rollout_sections import rollout_sections
from v2f.errors import InputError


def test_twin_and_envelope_share_the_pad_friction_by_default():
    parts = rollout_sections(None, [])
    assert parts["scene"].pad_friction == 0.5 and parts["envelope"].friction_coefficient == 0.5


def test_file_then_overrides(tmp_path):
    config = tmp_path / "rollout.toml"
    config.write_text("[task]\ntime_limit_s = 9.0\n[scene]\npad_friction = 0.8\n")
    parts = rollout_sections(config, ["task.time_limit_s=6"])
    assert parts["task"].time_limit_s == 6.0 and parts["scene"].pad_friction == 0.8


def test_invalid_task_names_the_file(tmp_path):
    config = tmp_path / "rollout.toml"
    config.write_text("[task]\ntime_limit_s = -1.0\n")
    with pytest.raises(InputError, match=r"rollout\.toml"):
        rollout_sections(config, [])
