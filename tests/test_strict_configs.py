"""Configs are read strictly: a hardware config names every device itself, unknown sections and keys are refused
with the nearest known name, and a campaign's name cannot lead its run directory out of runs/."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from v2f.campaign.plan import CampaignConfig
from v2f.cli import main
from v2f.errors import InputError

EXAMPLE = Path(__file__).resolve().parents[1] / "hw" / "example.toml"


def _without_section(section: str) -> str:
    """hw/example.toml less one [section] table."""
    out, skipping = [], False
    for line in EXAMPLE.read_text().splitlines():
        if line.startswith("["):
            skipping = line.strip() == f"[{section}]"
        if not skipping:
            out.append(line)
    return "\n".join(out) + "\n"


def _offline() -> list[str]:
    """Run in a new network namespace with nothing but loopback, where this machine allows it."""
    if shutil.which("unshare") and subprocess.run(["unshare", "-n", "true"], capture_output=True).returncode == 0:
        return ["unshare", "-n"]
    return []


@pytest.mark.parametrize(("section", "key"), [("robot", "host"), ("gripper", "url"), ("loadcell", "url")])
def test_a_hardware_config_without_a_device_section_is_refused_before_any_connection(tmp_path, section, key):
    """In an empty network namespace a connection attempt would fail as 'cannot connect': the refusal must come
    first, in one line, with nothing written."""
    config = tmp_path / "lab.toml"
    config.write_text(_without_section(section))
    out = tmp_path / "cell"
    command = [sys.executable, "-m", "v2f.cli", "run", "--backend", "hw", "--config", str(config), "--out", str(out)]
    done = subprocess.run([*_offline(), *command], capture_output=True, text=True, timeout=300)
    assert done.returncode == 2, done.stderr
    assert done.stderr.strip().splitlines() == [
        f"v2f: error: {config}: [{section}] {key} is not set: the hardware backend has no default device address"
    ]
    assert not out.exists()


def test_handoff_refuses_a_config_without_a_device_section_too(tmp_path, capsys):
    config = tmp_path / "lab.toml"
    config.write_text(_without_section("robot"))
    assert main(["handoff", "--config", str(config), "--out", str(tmp_path / "h")]) == 2
    assert "[robot] host is not set" in capsys.readouterr().err
    assert not (tmp_path / "h").exists()


def test_an_unknown_section_is_refused_with_the_nearest_name(tmp_path, capsys):
    config = tmp_path / "episode.toml"
    config.write_text("[envelop]\nsafety_factor = 0.5\n")
    assert main(["run", "--backend", "sim", "--config", str(config), "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"v2f: error: {config}: unknown section [envelop] (did you mean 'envelope'?)"]
    assert not (tmp_path / "r").exists()


def test_an_unknown_key_is_refused_with_the_nearest_name(tmp_path, capsys):
    config = tmp_path / "episode.toml"
    config.write_text("[envelope]\nsafety_factr = 0.5\n")
    assert main(["run", "--backend", "sim", "--config", str(config), "--out", str(tmp_path / "r")]) == 2
    assert "unknown key 'safety_factr' (did you mean 'safety_factor'?)" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["../escape_campaign", "a/b", "/abs", "..", ".hidden", ""])
def test_a_campaign_name_stays_a_plain_name(name, tmp_path):
    with pytest.raises(InputError, match="must be a plain name"):
        CampaignConfig(name=name)
    config = tmp_path / "c.toml"
    config.write_text(f'[campaign]\nname = "{name}"\n')
    with pytest.raises(InputError, match=rf"^{config}: campaign: name"):
        CampaignConfig.from_toml(config)
