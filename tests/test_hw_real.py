"""Hardware in the loop: the contract suite and a probe on the real cell. Marked `hardware` (never collected by
default or in CI); run beside the cell with `V2F_HW_CONFIG=hw/lab.toml pytest -m hardware`. The arm moves a few
centimetres from where it stands: clear the cell first."""

from __future__ import annotations

import os

import pytest
from backend_contract import ALL_CHECKS
from hw_fixtures import check_contract

from v2f.hw.backend import probe
from v2f.hw.config import load_hw_config

pytestmark = [
    pytest.mark.hardware,
    pytest.mark.skipif("V2F_HW_CONFIG" not in os.environ, reason="V2F_HW_CONFIG names the cell's TOML"),
]


@pytest.fixture(scope="module")
def config():
    return load_hw_config(os.environ["V2F_HW_CONFIG"])


def test_every_device_of_the_cell_answers(config):
    report, failures = probe(config.robot.host, config.gripper.url, config.loadcell.url)
    assert failures == [], report


@pytest.mark.parametrize("check", ALL_CHECKS, ids=[c.__name__ for c in ALL_CHECKS])
def test_the_cell_honours_the_backend_contract(config, check):
    check_contract(config, check)
