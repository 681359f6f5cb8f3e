"""Campaigns: resuming gives exactly the uninterrupted result set, Ray equals the process pool, the report builds."""

from __future__ import annotations

import json
import shutil

import pytest

from v2f.campaign.plan import CampaignConfig, plan
from v2f.campaign.report import build_report
from v2f.campaign.runner import RESULTS, read_results, run_campaign
from v2f.errors import InputError

CAMPAIGN = CampaignConfig(
    name="test",
    seed=4,
    cultivars=("Barhi",),
    hydrations=("Normal",),
    fruits_per_cell=1,
    safety_factors=(0.6, 0.9),
    policies=("v2f", "fixed:0.5"),
)


def _run_dir(tmp_path, name, small_model_dir):
    out = tmp_path / name
    shutil.copytree(small_model_dir, out / "model")
    return out


def _comparable(rows):
    return {r["rollout_id"]: {k: v for k, v in r.items() if k != "wall_s"} for r in rows}


@pytest.fixture(scope="module")
def uninterrupted(small_model_dir, tmp_path_factory):
    out = _run_dir(tmp_path_factory.mktemp("full"), "run", small_model_dir)
    return out, run_campaign(CAMPAIGN, out, workers=2, progress=False)


def test_plan_is_deterministic_with_a_seed_per_fruit():
    first, second = plan(CAMPAIGN), plan(CAMPAIGN)
    assert first == second and len(first) == 4
    # One fruit under both safety factors and both policies: a paired comparison.
    assert len({r.rollout_id for r in first}) == 4 and len({r.seed for r in first}) == 1


@pytest.mark.slow  # runs a campaign
def test_resumed_campaign_equals_the_uninterrupted_one(uninterrupted, small_model_dir, tmp_path):
    _, full = uninterrupted
    out = _run_dir(tmp_path, "run", small_model_dir)
    partial = run_campaign(CAMPAIGN, out, workers=1, limit=2, progress=False)
    assert len(partial) == 2
    with (out / RESULTS).open("a") as f:  # a crash mid-write leaves a torn line
        f.write('{"rollout_id": "Barhi-Normal-fixed:0.5-sf0.9-0')
    resumed = run_campaign(CAMPAIGN, out, workers=2, progress=False)
    assert len(resumed) == 4 and len(read_results(out / RESULTS)) == 4
    assert _comparable(resumed) == _comparable(full)
    again = run_campaign(CAMPAIGN, out, workers=1, progress=False)  # nothing left: nothing duplicated
    assert len(again) == 4 and len((out / RESULTS).read_text().splitlines()) == 4


@pytest.mark.slow  # runs a campaign
def test_local_ray_equals_the_process_pool(uninterrupted, small_model_dir, tmp_path):
    ray = pytest.importorskip("ray")
    _, full = uninterrupted
    out = _run_dir(tmp_path, "run", small_model_dir)
    try:
        rows = run_campaign(CAMPAIGN, out, workers=2, ray_address="local", progress=False)
    finally:
        ray.shutdown()
    assert _comparable(rows) == _comparable(full)


@pytest.mark.slow  # runs a campaign
def test_report_builds_from_a_small_run(uninterrupted):
    out, _ = uninterrupted
    html_path, md_path = build_report(out)
    page, md = html_path.read_text(), md_path.read_text()
    assert "Campaign" in page and page.count("data:image/png;base64,") >= 2
    assert "envelope.png" in md and "| Barhi | Normal | v2f |" in md and "Paired against v2f" in md


@pytest.mark.slow  # runs a campaign
def test_a_different_campaign_in_the_same_directory_is_refused(uninterrupted):
    from v2f.errors import InputError

    out, _ = uninterrupted
    with pytest.raises(InputError, match="another campaign"):
        run_campaign(CampaignConfig(name="other", seed=9), out, progress=False)


def test_campaign_toml_is_read_and_checked(tmp_path):
    from v2f.errors import InputError

    path = tmp_path / "c.toml"
    path.write_text('[campaign]\nname = "x"\ncultivars = ["Ajwa"]\nhydrations = ["Normal"]\nfruits_per_cell = 3\n')
    assert CampaignConfig.from_toml(path).fruits_per_cell == 3
    path.write_text('[campaign]\ncultivars = ["Medjool"]\n')
    with pytest.raises(InputError, match="unknown cultivar"):
        CampaignConfig.from_toml(path)
    assert json.loads(json.dumps(CAMPAIGN.__dict__, default=list))["name"] == "test"


def test_shipped_experiment_configs_parse():
    from pathlib import Path

    from v2f.config import read_toml_table

    root = Path(__file__).resolve().parents[1] / "experiments"
    sizes = {
        name: len(plan(CampaignConfig.from_toml(root / name)))
        for name in (
            "campaign_smoke.toml",
            "campaign_cells.toml",
            "campaign.toml",
            "policy_smoke.toml",
            "policy_compare.toml",
            "policy_robustness.toml",
        )
    }
    assert sizes == {
        "campaign_smoke.toml": 8,
        "campaign_cells.toml": 90,
        "campaign.toml": 270,
        "policy_smoke.toml": 18,
        "policy_compare.toml": 810,
        "policy_robustness.toml": 1305,
    }
    assert read_toml_table(root / "alpha_ablation.toml", "ablation")["seeds"] == 3


def test_a_config_without_a_campaign_table_is_a_clear_error(tmp_path):
    path = tmp_path / "other.toml"
    path.write_text("[scene]\npad_friction = 0.4\n")
    with pytest.raises(InputError, match=r"other.toml: needs a \[campaign\] table"):
        CampaignConfig.from_toml(path)


@pytest.mark.slow  # runs a campaign and a browser
def test_the_report_reads_in_a_real_browser(uninterrupted, tmp_path):
    """Headless Chromium (Debian's, driven by playwright) opens report.html: no console error, every image decoded,
    every table the page holds rendered, and a screenshot of the whole page."""
    sync_api = pytest.importorskip("playwright.sync_api")
    chromium = shutil.which("chromium")
    if chromium is None:
        pytest.skip("no chromium on PATH (make test installs Debian's)")
    out, _ = uninterrupted
    html_path, _ = build_report(out)
    source = html_path.read_text()
    errors = []
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, args=BROWSER_FLAGS)
        page = browser.new_page(viewport={"width": 1366, "height": 768})  # a laptop screen
        page.on("console", lambda message: errors.append(message.text) if message.type == "error" else None)
        page.on("pageerror", lambda error: errors.append(str(error)))
        page.goto(html_path.resolve().as_uri(), wait_until="load")
        images = page.eval_on_selector_all("img", "els => els.map(e => [e.complete, e.naturalWidth, e.alt])")
        tables = page.eval_on_selector_all("table", "els => els.map(e => e.rows.length)")
        overflow = page.evaluate("document.documentElement.scrollWidth - window.innerWidth")
        page.screenshot(path=str(tmp_path / "report.png"), full_page=True)
        browser.close()
    assert errors == []
    assert len(images) == source.count("<img") >= 2
    assert all(complete and width > 0 for complete, width, _ in images), images
    alts = {alt for _, _, alt in images}
    assert {"Front: damage against success per policy and rig", "Success and damage per policy and cell"} <= alts
    assert len(tables) == source.count("<table") >= 2 and all(rows >= 2 for rows in tables), tables
    assert overflow <= 0, "the page scrolls sideways on a 1366 px screen"
    assert (tmp_path / "report.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# Headless, as root, with none of Chromium's background connections (this machine reaches no network).
BROWSER_FLAGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


@pytest.mark.parametrize(
    "axis, values, message",
    [
        ("cultivars", (), "cultivars is empty"),
        ("hydrations", (), "hydrations is empty"),
        ("cultivars", ("Ajwa", "Ajwa"), "cultivars repeats Ajwa"),
        ("hydrations", ("Dried", "Normal", "Dried"), "hydrations repeats Dried"),
        ("safety_factors", (0.6, 0.6), "safety_factors repeats 0.6"),
        ("safety_factors", (0.6, 0.6000001), "print alike"),
        ("policies", ("v2f", "v2f"), "policies repeats v2f"),
        ("assumption_errors", ("none", "none"), "assumption_errors repeats none"),
    ],
)
def test_a_campaign_axis_is_a_set_of_at_least_one_value(axis, values, message):
    with pytest.raises(InputError, match=message):
        CampaignConfig(name="sets", **{axis: values})


def test_rollout_ids_are_unique_over_every_axis():
    config = CampaignConfig(
        name="ids",
        cultivars=("Ajwa", "Sagai"),
        hydrations=("Dried", "Normal"),
        fruits_per_cell=3,
        safety_factors=(0.6, 0.65, 0.9),
        policies=("v2f", "fixed:0.3", "v2f:p20+fast"),
        assumption_errors=("none", "friction+20%"),
        pads=("foam", "acrylic"),
    )
    rollouts = plan(config)
    ids = [r.rollout_id for r in rollouts]
    assert len(ids) == len(set(ids)) > 300
    # Every value of every axis is planned.
    for axis, field in (("cultivars", "cultivar"), ("safety_factors", "safety_factor"), ("pads", "pads")):
        assert {getattr(r, field) for r in rollouts} == set(getattr(config, axis))
