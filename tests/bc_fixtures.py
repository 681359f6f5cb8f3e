"""A behaviour-cloning policy trained the way the README's tour trains one: V2F episodes of the twin recorded,
exported as a LeRobot dataset, then `v2f train-bc`."""

from __future__ import annotations

from pathlib import Path

from v2f.cli import main


def train_bc_policy(small_model, root: Path, seeds, epochs: int = 600) -> Path:
    """The policy directory trained on V2F's Ajwa episodes at `seeds` (each must place its fruit)."""
    from v2f.control.episode import EpisodeConfig, run_episode
    from v2f.control.policy import resolve_policy
    from v2f.control.recorder import RecorderConfig

    model, metadata = small_model
    runs = []
    for seed in seeds:
        # v2f, as experiments/bc_demos.toml records it (a campaign's policies default to v2f)
        config = EpisodeConfig("Ajwa", "Normal", seed)
        policy, record = resolve_policy("v2f"), RecorderConfig()
        result = run_episode(config, model, metadata, rescan_deformed=False, policy=policy, record=record)
        assert result.log.outcome == "placed"
        runs.append(root / f"run-{seed}")
        runs[-1].mkdir()
        result.recorder.save(runs[-1], result.recording_meta())
    assert main(["export", "lerobot", *map(str, runs), "--out", str(root / "data")]) == 0
    assert (
        main(["train-bc", str(root / "data"), "--epochs", str(epochs), "--out", str(root / "policy"), "--quiet"]) == 0
    )
    return root / "policy"
