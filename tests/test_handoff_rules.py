"""The handoff's agreement rule and the dry run's hardware config (control.handoff, control.cell)."""

from types import SimpleNamespace

import pytest

from v2f.control.cell import emulated_hw_config
from v2f.control.handoff import agrees, cell_report, last_count_step_n
from v2f.errors import InputError
from v2f.hw.config import GripperConfig, HardwareConfig, LoadCellConfig, RobotConfig, to_toml
from v2f.hw.safety import SafetyLimits


@pytest.mark.parametrize(("cell_outcome", "cell_hold_n", "expected"), [
    ("placed", 4.0, True),     # identical
    ("placed", 4.5, True),     # +12.5 %
    ("placed", 3.5, True),     # -12.5 %
    ("placed", 4.75, False),   # +18.75 %
    ("placed", 3.25, False),   # -18.75 %
    ("aborted", 4.0, False),   # same force, other outcome
])  # fmt: skip
def test_cell_agrees_with_the_twin_on_outcome_and_hold_force_within_15_percent(cell_outcome, cell_hold_n, expected):
    assert agrees("placed", 4.0, cell_outcome, cell_hold_n) is expected


def test_a_cell_one_pos_count_from_the_twin_agrees_when_the_count_exceeds_15_percent():
    # The twin stopped at 0.376 N, the cell one count later at 0.453 N (+20 %); that count added 0.09 N.
    assert agrees("placed", 0.376, "placed", 0.453, count_step_n=0.09)
    assert not agrees("placed", 0.376, "placed", 0.453, count_step_n=0.05)
    assert last_count_step_n([(0.0, 164, 0.292), (0.1, 165, 0.363), (0.2, 166, 0.453)]) == pytest.approx(0.09)
    assert last_count_step_n([(0.0, 164, 0.292)]) == 0.0


def test_cell_report_carries_the_cell_log_and_the_verdict():
    twin = SimpleNamespace(log=SimpleNamespace(outcome="placed", hold_force_n=2.0, force_trace=[]))
    log = {"outcome": "placed", "reason": "", "hold_force_n": 2.2, "setpoint": {"F_set_N": 2.1}}
    assert cell_report(log, twin) == {"outcome": "placed", "reason": "", "hold_force_N": 2.2, "F_set_N": 2.1,
                                      "twin_hold_force_N": 2.0, "agrees_with_twin": True}  # fmt: skip
    refused = {"outcome": "refused", "reason": "envelope", "hold_force_n": 0.0, "setpoint": None}
    report = cell_report(refused, twin)
    assert report["F_set_N"] is None and report["agrees_with_twin"] is False


def _write(path, config):
    path.write_text(to_toml(config))
    return path


def _devices(host: str) -> dict:
    """Every device address, as every hardware config must state them (there is no default address)."""
    return {
        "robot": RobotConfig(host=host),
        "gripper": GripperConfig(url=f"socket://{host}:63352"),
        "loadcell": LoadCellConfig(url=f"socket://{host}:5000"),
    }


def test_dry_run_takes_the_emulators_devices_and_the_cells_safety_limits(tmp_path):
    generated = _write(tmp_path / "generated.toml", HardwareConfig(**_devices("127.0.0.7")))
    cell = _write(
        tmp_path / "cell.toml",
        HardwareConfig(**_devices("127.0.0.9"), safety=SafetyLimits(max_force_n=3.0, max_tcp_speed_m_s=0.1)),
    )
    hw = emulated_hw_config(generated, cell, ["robot.stale_s=0.05", "safety.max_force_n=2.5"])
    assert hw.robot.host == "127.0.0.7" and hw.robot.stale_s == 0.05
    assert hw.gripper.url == "socket://127.0.0.7:63352"
    assert hw.safety.max_force_n == 2.5 and hw.safety.max_tcp_speed_m_s == 0.1
    assert hw.source == generated


def test_dry_run_without_a_cell_config_keeps_the_generated_limits(tmp_path):
    generated = _write(
        tmp_path / "generated.toml", HardwareConfig(**_devices("127.0.0.7"), safety=SafetyLimits(max_force_n=4.0))
    )
    assert emulated_hw_config(generated, None, []).safety.max_force_n == 4.0
    with pytest.raises(InputError, match="max_force_n"):
        emulated_hw_config(generated, None, ["safety.max_force_n=-1"])
