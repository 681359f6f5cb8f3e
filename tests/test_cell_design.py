"""The twin as the cell's design tool: policies as classes with modifiers, transport chosen per fruit from the slip
margin, cycle time, the rig's pads, and the report's front."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from v2f.campaign.plan import CampaignConfig, plan
from v2f.campaign.report import campaign_rows, front_points, fruits_per_hour, place_labels
from v2f.control.controller import ControllerConfig
from v2f.control.episode import EpisodeConfig, run_episode
from v2f.control.policy import (
    POLICIES,
    Policy,
    fast_schedule,
    fast_transport_acceleration_m_s2,
    register,
    resolve_policy,
)
from v2f.errors import InputError
from v2f.hw.safety import SafetyLimits
from v2f.physics.slip import coulomb_min_grip_force_n, max_acceleration_at_margin_m_s2, slip_margin
from v2f.robot.pads import pad_rig
from v2f.robot.ur10e import (
    CELL_PRESETS,
    DEFAULT_CELL,
    FAR_HOME_Q,
    FENCED_MARGIN,
    UR10E_MAX_JOINT_SPEED_RAD_S,
    UR10E_MAX_TCP_SPEED_M_S,
)

COLLABORATIVE = CELL_PRESETS[DEFAULT_CELL]


def test_the_transport_acceleration_inverts_the_coulomb_minimum():
    rng = np.random.default_rng(0)
    mass, mu, a, margin = rng.uniform(0.005, 0.02, 50), rng.uniform(0.2, 0.8, 50), rng.uniform(0, 5, 50), 1.5
    force = margin * coulomb_min_grip_force_n(mass, mu, a)
    np.testing.assert_allclose(max_acceleration_at_margin_m_s2(force, mass, mu, margin), a, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(slip_margin(force, mass, mu, a), margin, rtol=1e-12)
    # Clamped: never below the envelope's a_max (the set-point clears it), never above the stated maximum.
    assert fast_transport_acceleration_m_s2(0.01, 0.01, 0.5, 1.5, 0.5) == 0.5
    assert fast_transport_acceleration_m_s2(5.0, 0.01, 0.5, 1.5, 0.5) == COLLABORATIVE.tcp_accel_m_s2
    assert fast_transport_acceleration_m_s2(50.0, 0.01, 0.5, 1.5, 0.5, 4.0) == 4.0
    between = margin * float(coulomb_min_grip_force_n(0.01, 0.5, 0.8))
    assert fast_transport_acceleration_m_s2(between, 0.01, 0.5, margin, 0.5) == pytest.approx(0.8, rel=1e-12)


def test_fast_moves_at_the_cells_safety_limits():
    limits, fast = SafetyLimits(), fast_schedule(COLLABORATIVE).motion
    assert (fast.joint_speed_rad_s, fast.joint_accel_rad_s2) == (
        limits.max_joint_speed_rad_s,
        limits.max_joint_accel_rad_s2,
    )
    assert (fast.linear_speed_m_s, fast.free_accel_m_s2) == (limits.max_tcp_speed_m_s, limits.max_tcp_accel_m_s2)
    assert limits.max_tcp_accel_m_s2 >= COLLABORATIVE.tcp_accel_m_s2


def test_the_fenced_preset_keeps_its_margin_below_the_ur10es_own_limits():
    fenced = CELL_PRESETS["fenced"]
    assert fenced.tcp_speed_m_s == pytest.approx(FENCED_MARGIN * UR10E_MAX_TCP_SPEED_M_S)
    assert fenced.joint_speed_rad_s == pytest.approx(FENCED_MARGIN * UR10E_MAX_JOINT_SPEED_RAD_S)
    assert fenced.tcp_speed_m_s > COLLABORATIVE.tcp_speed_m_s and fenced.joint_speed_rad_s > 1.0
    # A safety layer may be set to the fenced preset: it stays within the devices' published limits.
    SafetyLimits(
        max_tcp_speed_m_s=fenced.tcp_speed_m_s,
        max_tcp_accel_m_s2=fenced.tcp_accel_m_s2,
        max_joint_speed_rad_s=fenced.joint_speed_rad_s,
        max_joint_accel_rad_s2=fenced.joint_accel_rad_s2,
    )
    with pytest.raises(InputError, match=r"controller\.cell"):
        ControllerConfig(cell="reckless")


def test_a_modifier_combines_with_every_set_point_policy():
    for name in ("v2f", "v2f-paper", "v2f-least:p20", "v2f-refine", "fixed:0.4", "oracle"):
        plain, fast = resolve_policy(name), resolve_policy(name + "+fast")
        assert type(fast) is type(plain) and fast.fast and not plain.fast and fast.name == name + "+fast"
        assert replace(fast, name=plain.name, fast=False) == plain  # the modifier changes nothing else


def test_a_new_policy_is_one_class(small_model):
    @register("half-v2f")
    class HalfV2F(Policy):
        """Half of v2f's set-point, never below the envelope's floor (a test policy)."""

        def decide(self, predicted, envelope, truth):
            f_set = max(0.5 * predicted.F_set_N, envelope.slip_floor_n(predicted.F_slip_N))
            return replace(predicted, F_set_N=f_set)

    try:
        policy = resolve_policy("half-v2f:p20+fast")
        assert isinstance(policy, HalfV2F) and policy.lower_bound_percentile == 20 and policy.fast
        with pytest.raises(InputError, match=r"half-v2f\[:p<P>\]"):
            resolve_policy("half")
        config = EpisodeConfig(cultivar="Ajwa", seed=3)
        result = run_episode(config, *small_model, policy=resolve_policy("half-v2f"), rescan_deformed=False)
        reference = run_episode(config, *small_model, policy=resolve_policy("v2f"), rescan_deformed=False)
        assert result.log.policy == "half-v2f" and result.log.outcome == "placed", result.log.events
        assert result.log.hold_force_n < 0.8 * reference.log.hold_force_n
    finally:
        del POLICIES["half-v2f"]


def test_fast_transport_is_judged_at_the_acceleration_it_used(small_model):
    config = EpisodeConfig(cultivar="Ajwa", seed=3)
    slow = run_episode(config, *small_model, policy=resolve_policy("v2f"), rescan_deformed=False)
    fast = run_episode(config, *small_model, policy=resolve_policy("v2f+fast"), rescan_deformed=False)
    for result in (slow, fast):
        assert result.log.outcome == "placed" and result.checks.success, result.log.events
    s, log = fast.log.setpoint, fast.log
    expected = fast_transport_acceleration_m_s2(
        min(log.hold_force_n, s.F_set_N),
        s.mass_g / 1000,
        config.envelope.friction_coefficient,
        config.envelope.slip_margin_required,
        config.envelope.max_acceleration_m_s2,
    )
    assert log.transport_accel_m_s2 == expected > slow.log.transport_accel_m_s2 == config.envelope.max_acceleration_m_s2
    margin = slip_margin(log.hold_force_n, s.mass_g / 1000, config.envelope.friction_coefficient, expected)
    assert fast.checks.slip_margin == pytest.approx(float(margin), rel=1e-12)
    assert fast.checks.slip_margin >= config.envelope.slip_margin_required * min(1.0, log.hold_force_n / s.F_set_N)
    # The same force on the same fruit: the cycle shortens by at least a quarter, the hold within one count.
    assert fast.log.cycle_time_s < 0.75 * slow.log.cycle_time_s
    assert abs(fast.log.hold_force_n - slow.log.hold_force_n) < 0.12
    assert json.loads(json.dumps(fast.log.to_json()))["cycle_time_s"] == pytest.approx(fast.log.cycle_time_s)


def test_pad_rigs_parse_and_refuse():
    assert pad_rig("foam").compliance_m_n == pytest.approx(1 / 500) and pad_rig("acrylic").compliance_m_n == 0.0
    assert pad_rig("2000").layer_stiffness_n_m == 2000.0 and not pad_rig("2000").rigid
    for bad in ("rubber", "0", "-5", "nan", "1e9"):
        with pytest.raises(InputError, match="foam, acrylic or a layer stiffness"):
            pad_rig(bad)
    with pytest.raises(InputError, match=r"scene\.pads"):
        EpisodeConfig(scene=replace(EpisodeConfig().scene, pads="glass"))


def test_rigid_pads_put_every_count_into_the_fruit(small_model):
    """Acrylic pads: the layer does not move, so one POS count indents the fruit by the whole finger step and adds
    more force than through the foam, whose compliance is in series with the fruit's."""
    increments = {}
    for pads in ("foam", "acrylic"):
        base = EpisodeConfig(cultivar="Barhi", hydration="Dried", seed=3)
        config = replace(base, scene=replace(base.scene, pads=pads))
        result = run_episode(config, *small_model, policy=resolve_policy("fixed:0.3"), rescan_deformed=False)
        forces = np.array([f for _, _, f in result.log.force_trace])
        touching = np.diff(forces[forces > 0.02])
        increments[pads] = float(np.median(touching)) if touching.size else np.inf
        layer = [result.world.twin.model.joint(f"{side}_pad_layer") for side in ("left", "right")]
        travel = max(abs(float(result.world.twin.data.qpos[j.qposadr[0]])) for j in layer)
        assert travel <= (2e-6 if pads == "acrylic" else 4e-3)
    assert increments["acrylic"] > 1.5 * increments["foam"], increments


def test_every_rig_meets_the_same_fruits():
    c = CampaignConfig(cultivars=("Ajwa",), hydrations=("Normal",), fruits_per_cell=2, pads=("foam", "acrylic"))
    rollouts = plan(c)
    assert len(rollouts) == 4 and len({r.rollout_id for r in rollouts}) == 4
    by_fruit = {}
    for r in rollouts:
        by_fruit.setdefault(r.k, set()).add((r.seed, r.friction, r.mass_scale))
        assert f"scene.pads={r.pads}" in r.overrides(c)
    assert all(len(draws) == 1 for draws in by_fruit.values())
    with pytest.raises(InputError, match="pads"):
        CampaignConfig(pads=("foam", "foam"))
    with pytest.raises(InputError, match="pads"):
        CampaignConfig(pads=("felt",))


def _rows(records):
    base = {"cultivar": "Ajwa", "hydration": "Normal", "safety_factor": 0.9, "slip": False, "k": 0}
    return campaign_rows([base | r for r in records])


def test_fruits_per_hour_counts_placed_intact_fruits_over_every_cycle():
    rows = _rows(
        [
            {"policy": "a", "outcome": "placed", "success": True, "damage": False, "cycle_time_s": 8.0},
            {"policy": "a", "outcome": "placed", "success": True, "damage": False, "cycle_time_s": 10.0},
            {"policy": "a", "outcome": "refused", "success": False, "damage": None, "cycle_time_s": 0.5},
            {"policy": "b", "outcome": "placed", "success": False, "damage": True, "cycle_time_s": 6.0},
        ]
    )
    assert fruits_per_hour(rows[rows.policy == "a"]) == round(3600 * 2 / 18.5, 1)
    assert fruits_per_hour(rows[rows.policy == "b"]) is None  # damaged: not counted at any speed
    assert fruits_per_hour(rows[rows.policy == "a"].assign(cycle_time_s=np.nan)) is None  # old rows: no claim


def test_every_point_of_the_front_is_labelled_and_no_label_covers_another():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    records = []
    for i, (policy, s) in enumerate([("v2f", 0.7), ("v2f+fast", 0.7), ("least", 0.9), ("least+fast", 0.9)] * 2):
        for k in range(10):
            placed = k < 10 * s
            records.append(
                {
                    "policy": policy if i < 4 else f"{policy}-b",
                    "outcome": "placed" if placed else "refused",
                    "success": placed,
                    "damage": k == 9 and i % 3 == 0,
                    "cycle_time_s": 7.0 + i,
                    "k": k,
                }
            )
    rows = _rows(records)
    points = front_points(rows)
    assert sorted(a for p in points for a in p["arms"]) == sorted(str(a) for a in rows.arm.cat.categories)
    fig, ax = plt.subplots(figsize=(7.5, 5))
    ax.set_xlim(-0.05, 1.3)
    ax.set_ylim(-0.05, 0.3)
    fig.canvas.draw()
    texts = place_labels(ax, points)
    boxes = [t.get_window_extent(fig.canvas.get_renderer()) for t in texts]
    assert len(texts) == len(points)
    assert not any(a.overlaps(b) for i, a in enumerate(boxes) for b in boxes[i + 1 :])
    plt.close(fig)


def test_a_campaign_pairs_the_same_fruits_across_cells_and_homes():
    config = CampaignConfig(
        cultivars=("Ajwa",),
        hydrations=("Normal",),
        fruits_per_cell=1,
        cells=("collaborative", "fenced"),
        homes=("near", "far"),
    )
    rollouts = plan(config)
    assert len(rollouts) == 4 and len({(r.seed, r.friction, r.mass_scale) for r in rollouts}) == 1
    ids = {r.rollout_id for r in rollouts}
    assert ids == {f"Ajwa-Normal-v2f-sf0.9{s}-000" for s in ("", "-fenced", "-homefar", "-fenced-homefar")}
    fenced_far = next(r for r in rollouts if r.cell == "fenced" and r.home == "far")
    settings = dict(o.split("=", 1) for o in fenced_far.overrides(config))
    assert settings["controller.cell"] == "fenced"
    assert np.allclose([float(v) for v in settings["controller.home_q"].split(",")], FAR_HOME_Q, rtol=0, atol=0)
    for axis, value in (("cells", ("reckless",)), ("homes", ("moon",))):
        with pytest.raises(InputError, match=f"{axis}: unknown"):
            CampaignConfig(**{axis: value})
