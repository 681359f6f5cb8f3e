"""The handoff's agreement rule and the dry run's hardware config (control.handoff, control.cell)."""

from types import SimpleNamespace

import pytest

from v2f.control.cell import emulated_hw_config
from v2f.control.handoff import agrees, cell_report, curve_deviations_n, last_count_step_n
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


def _twin(hold_n: float, trace, refinement=None) -> SimpleNamespace:
    """The parts of a twin EpisodeResult the verdict reads."""
    log = SimpleNamespace(outcome="placed", hold_force_n=hold_n, force_trace=trace, refinement=refinement)
    return SimpleNamespace(
        log=log,
        config=SimpleNamespace(controller=SimpleNamespace(contact_force_n=0.02)),
        world=SimpleNamespace(load_cell_noise_n=0.004),
    )


# The twin's closing curve of an Ajwa on the emulated cell's fruit (t, POS, force): it held at count 168.
TWIN_CURVE = [(0.0, 160, -0.06), (0.1, 161, 0.070), (0.2, 162, 0.138), (0.3, 164, 0.286), (0.4, 165, 0.364),
              (0.5, 166, 0.447), (0.6, 167, 0.525), (0.7, 168, 0.609)]  # fmt: skip
# A faithful cell whose own in-hand bound stopped it two counts earlier, striding over 162 and 164.
CELL_CURVE = [(0.0, 160, 0.01), (0.1, 161, 0.056), (0.2, 163, 0.210), (0.3, 165, 0.376), (0.4, 166, 0.446)]


def test_cell_report_carries_the_cell_log_and_the_verdict():
    twin = _twin(2.0, [])
    log = {"outcome": "placed", "reason": "", "hold_force_n": 2.2, "setpoint": {"F_set_N": 2.1}}
    assert cell_report(log, twin) == {"outcome": "placed", "reason": "", "hold_force_N": 2.2, "F_set_N": 2.1,
                                      "twin_hold_force_N": 2.0, "hold_set_by": "set-point", "curve_deviations": [],
                                      "agrees_with_twin": True}  # fmt: skip
    refused = {"outcome": "refused", "reason": "envelope", "hold_force_n": 0.0, "setpoint": None}
    report = cell_report(refused, twin)
    assert report["F_set_N"] is None and report["agrees_with_twin"] is False


def test_closing_curves_agree_within_15_percent_and_the_reading_noise_between_the_twins_counts():
    assert curve_deviations_n(TWIN_CURVE, CELL_CURVE, 0.02, 0.004) == []
    # At 163, between the twin's 162 and 164, the twin's curve says 0.212 N; the allowance is 15 % of it + 22.6 mN.
    high = [(0.0, 163, 0.212 * 1.15 + 0.0226 + 0.005)]
    assert curve_deviations_n(TWIN_CURVE, high, 0.02, 0.004) == [(163, pytest.approx(0.005, abs=1e-3))]
    # A load cell reading 25 % low (a wrong scale) disagrees at the counts where 15 % + the noise is exceeded.
    low = [(t, p, 0.75 * f) for t, p, f in TWIN_CURVE]
    assert [p for p, _ in curve_deviations_n(TWIN_CURVE, low, 0.02, 0.004)] == [164, 165, 166, 167, 168]
    # Untouched readings and counts beyond the twin's touching range are not compared.
    beyond = [(0.0, 159, 0.5), (0.1, 170, 2.0)]
    assert curve_deviations_n(TWIN_CURVE, beyond, 0.02, 0.004) == []


def test_an_in_hand_hold_is_judged_by_the_curve_and_a_set_point_hold_by_its_force():
    cell = {"outcome": "placed", "reason": "", "hold_force_n": 0.446, "setpoint": {"F_set_N": 0.575},
            "force_trace": CELL_CURVE, "refinement": {"e_star_pa": 9.9e5}}  # fmt: skip
    # Two counts below the twin's hold (-27 %): the in-hand bound's own evidence, with the same curve.
    report = cell_report(cell, _twin(0.609, TWIN_CURVE, refinement=object()))
    assert report["hold_set_by"] == "in-hand bound" and report["agrees_with_twin"]
    # The same hold set by the set-point alone disagrees.
    report = cell_report(cell | {"refinement": None}, _twin(0.609, TWIN_CURVE))
    assert report["hold_set_by"] == "set-point" and not report["agrees_with_twin"]
    # An in-hand hold on a curve 25 % low disagrees, and the report names the counts.
    low = cell | {"force_trace": [(t, p, 0.75 * f) for t, p, f in TWIN_CURVE]}
    report = cell_report(low, _twin(0.609, TWIN_CURVE, refinement=object()))
    assert not report["agrees_with_twin"]
    assert [d["POS"] for d in report["curve_deviations"]] == [164, 165, 166, 167, 168]
    # Another outcome never agrees.
    assert not cell_report(cell | {"outcome": "aborted"}, _twin(0.609, TWIN_CURVE, refinement=object()))[
        "agrees_with_twin"
    ]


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
