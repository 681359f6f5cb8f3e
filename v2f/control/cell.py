"""An episode on the cell: the real devices of its hardware config, or, for a dry run, the twin-backed emulators of
every device held to the cell's own safety limits."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from v2f.control.episode import EpisodeConfig
from v2f.control.policy import Policy
from v2f.hw.config import HardwareConfig, load_hw_config


def emulated_hw_config(generated: Path, cell_config: Path | None, overrides: list[str]) -> HardwareConfig:
    """The devices of the emulators' generated config with the safety limits of the cell's config (the generated
    config's when there is none), so a dry run is stopped where the real run would be. `overrides` are hardware
    `section.key=value` items; the `safety.` ones apply to the limits."""
    device_overrides = [o for o in overrides if not o.startswith("safety.")]
    safety_overrides = [o for o in overrides if o.startswith("safety.")]
    devices = load_hw_config(generated, device_overrides)
    return replace(devices, safety=load_hw_config(cell_config or generated, safety_overrides).safety)


def run_cell_episode(
    episode: EpisodeConfig,
    model,
    metadata: dict,
    cell_config: Path | None,
    overrides: list[str],
    emulate: bool,
    emulator_dir: Path,
    emulator_host: str,
    policy: Policy | None = None,
    record_to: Path | None = None,
) -> dict:
    """The episode on the cell of `cell_config`, or on emulators started in `emulator_dir` and serving on
    `emulator_host` when `emulate` (their summary under "emulator"); the hardware run's JSON result."""
    from v2f.control.hw_episode import emulated_workcell, emulator_summary, run_hw_episode

    if not emulate:
        hw = load_hw_config(cell_config, overrides)
        return run_hw_episode(hw, episode, model, metadata, policy, record_to).to_json()
    with emulated_workcell(episode, emulator_dir, emulator_host, cell_config) as ready:
        hw = emulated_hw_config(Path(ready["config"]), cell_config, overrides)
        result = run_hw_episode(hw, episode, model, metadata, policy, record_to).to_json()
        result["emulator"] = emulator_summary(emulator_host)
    return result
