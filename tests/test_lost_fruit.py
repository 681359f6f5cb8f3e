"""A fruit the judge cannot find is an outcome, "lost", never an input error: the episode exits 1 with its result,
states and recording written. The fruit is driven out of the camera's view by a place stand 0.45 m along the
table (and the place offset that reaches it): the arm puts it down where the camera does not look."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from hw_fixtures import fresh_host

from v2f.campaign.plan import CampaignConfig
from v2f.campaign.runner import run_campaign
from v2f.cli import main
from v2f.control.env_rollouts import EnvEpisode, env_checks
from v2f.model.setpoint import GraspEnvelopeConfig
from v2f.sim.suite import EpisodeFruit

OUT_OF_VIEW = ("scene.place_stand_m=0.8,0.4", "controller.place_offset_m=0.0,0.45,0.0")
SET_OUT_OF_VIEW = [arg for setting in OUT_OF_VIEW for arg in ("--set", setting)]


def test_a_twin_episode_whose_fruit_leaves_the_view_is_lost_with_everything_written(small_model_dir, tmp_path):
    out = tmp_path / "lost"
    command = ["run", "--backend", "sim", "--policy", "fixed:0.3", "--cultivar", "Ajwa", "--seed", "0"]
    assert main([*command, "--model", str(small_model_dir), *SET_OUT_OF_VIEW, "--out", str(out)]) == 1
    result = json.loads((out / "result.json").read_text())
    assert result["checks"]["outcome"] == "lost" and result["checks"]["success"] is False
    assert "re-scan found no fruit" in result["checks"]["reason"]
    assert (out / "states.npz").is_file() and (out / "recording.npz").is_file()
    with np.load(out / "states.npz") as states:
        assert len(states[states.files[0]]) > 100


@pytest.mark.slow
def test_a_campaign_counts_a_lost_fruit_and_goes_on(small_model_dir, tmp_path):
    out = tmp_path / "campaign"
    shutil.copytree(small_model_dir, out / "model")
    config = CampaignConfig(
        name="lost",
        seed=0,
        cultivars=("Ajwa",),
        hydrations=("Normal",),
        fruits_per_cell=1,
        safety_factors=(0.6,),
        policies=("fixed:0.3", "fixed:0.4"),
        episode_overrides=OUT_OF_VIEW,
    )
    rows = run_campaign(config, out, workers=1, progress=False)
    assert len(rows) == 2 and {r["outcome"] for r in rows} == {"lost"}
    assert not any(r["success"] for r in rows)


def test_a_rollout_whose_fruit_falls_is_lost():
    fruit = EpisodeFruit("Ajwa", "Normal", 0, 0.02, 0.03, 0.007, 2e-3, 1.1)
    episode = EnvEpisode(0, fruit, "v2f", None, None, "fallen", 10, 0.0, height_m=[0.0, 0.01, -0.1])
    episode.load_cell_n, episode.tcp_height_m, episode.deformation_fraction = [0.0] * 3, [0.0, 0.01, 0.02], [0.1] * 3
    checks = env_checks(episode, GraspEnvelopeConfig())
    assert checks.outcome == "lost" and not checks.success


@pytest.mark.slow
def test_a_dry_run_whose_fruit_leaves_the_view_is_lost(small_model_dir, tmp_path):
    out = tmp_path / "cell"
    command = ["run", "--backend", "hw", "--emulate", "--emulator-host", fresh_host(), "--cultivar", "Sagai"]
    files = ["--hydration", "Dried", "--model", str(small_model_dir), "--out", str(out)]
    assert main([*command, *files, *SET_OUT_OF_VIEW]) == 1
    result = json.loads((out / "result.json").read_text())
    assert result["log"]["outcome"] == "lost"
    assert "re-scan found no fruit" in result["log"]["reason"] and result["checks"]["success"] is False
