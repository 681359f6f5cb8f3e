"""Bad inputs outside the CLI and the model (issue #16, defects 5 and 8): each is a one-line InputError naming the
input, or, for a CSV with a byte-order mark, accepted; `v2f report` only reads results.jsonl."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from v2f.errors import InputError

LATIN1 = "caf\xe9 = 1\n".encode("latin-1")  # not UTF-8
CAMPAIGN_HEAD = '[campaign]\nname = "t"\ncultivars = ["Ajwa"]\nhydrations = ["Normal"]\n'


def campaign_toml(tmp_path: Path, body: str) -> Path:
    path = tmp_path / "campaign.toml"
    path.write_text(CAMPAIGN_HEAD + body)
    return path


@pytest.mark.parametrize(("body", "words"), [
    ("fruits_per_cell = 1.7\n", "whole number"),
    ("fruits_per_cell = true\n", "expected a number"),
    ("friction_range = [0.5]\n", "expected 2 values"),
    ("mass_scale_range = [0.9, 1.0, 1.1]\n", "expected 2 values"),
    ("friction_range = 0.5\n", "expected a list"),
    ("camera_jitter_m = nan\n", "finite"),
])  # fmt: skip
def test_campaign_settings_are_refused(tmp_path, body, words):
    from v2f.campaign.plan import CampaignConfig

    with pytest.raises(InputError, match=words):
        CampaignConfig.from_toml(campaign_toml(tmp_path, body))


def test_a_non_utf8_toml_is_a_one_line_error(tmp_path):
    from v2f.campaign.plan import CampaignConfig
    from v2f.config import read_toml_table

    path = tmp_path / "bad.toml"
    path.write_bytes(b"[campaign]\n" + LATIN1)
    with pytest.raises(InputError, match="not UTF-8"):
        CampaignConfig.from_toml(path)
    with pytest.raises(InputError, match=r"bad\.toml"):
        read_toml_table(path, "lab")


def test_a_negative_limit_is_refused(tmp_path):
    from v2f.campaign.plan import CampaignConfig
    from v2f.campaign.runner import run_campaign

    with pytest.raises(InputError, match="--limit"):
        run_campaign(CampaignConfig(), tmp_path / "run", limit=-1, progress=False)
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("setting", ["speed_mm_per_min=0", "sample_rate_hz=-1", "sample_rate_hz=1e12",
                                     "load_cell_noise_n=-1", "stop_after_rupture=0.5", "speed_mm_per_min=nan",
                                     "area_noise_fraction=2"])  # fmt: skip
def test_lab_settings_are_checked(setting):
    from v2f.config import build_config
    from v2f.lab.compression import CompressionTestConfig

    with pytest.raises(InputError, match=setting.split("=")[0]):
        build_config(CompressionTestConfig, {}, [setting])


def test_lab_settings_that_would_not_fit_in_memory_are_refused():
    from v2f.lab.compression import CompressionTestConfig

    CompressionTestConfig(speed_mm_per_min=1.0, sample_rate_hz=1000.0)  # 60 000 samples per mm: fine
    with pytest.raises(InputError, match="samples per mm"):
        CompressionTestConfig(speed_mm_per_min=0.1, sample_rate_hz=20000.0)


@pytest.fixture(scope="module")
def dataset_text() -> str:
    from v2f.lab.compression import CompressionTestConfig
    from v2f.lab.dataset import make_dataset, to_csv_text

    return to_csv_text(make_dataset(6, 0, CompressionTestConfig(), progress=False))


def test_a_csv_with_a_byte_order_mark_is_read(tmp_path, dataset_text):
    from v2f.lab.dataset import load_dataset

    path = tmp_path / "bom.csv"
    path.write_bytes(b"\xef\xbb\xbf" + dataset_text.encode())
    assert len(load_dataset(path)) == 6


def test_a_non_utf8_csv_is_a_one_line_error(tmp_path):
    from v2f.lab.dataset import load_dataset

    path = tmp_path / "latin1.csv"
    path.write_bytes(LATIN1)
    with pytest.raises(InputError, match=r"latin1\.csv: not UTF-8"):
        load_dataset(path)


@pytest.mark.parametrize(("column", "value"), [("Y0_cm", "1e308"), ("E_kPa", "1e300"), ("truth_mass_g", "-1e200")])
def test_implausible_values_are_refused(tmp_path, dataset_text, column, value):
    import csv
    import io

    from v2f.lab.dataset import load_dataset

    rows = list(csv.reader(io.StringIO(dataset_text)))
    rows[1][rows[0].index(column)] = value
    path = tmp_path / "huge.csv"
    with path.open("w", newline="") as f:
        csv.writer(f).writerows(rows)
    with pytest.raises(InputError, match=f"line 2, column {column}: .*not a plausible value"):
        load_dataset(path)


@pytest.mark.parametrize(("text", "words"), [
    ('{"Y0_cm": true, "Z0_cm": 3.5, "A0_cm2": 7.0}', "Y0_cm must be a positive finite number, got True"),
    ('{"Y0_cm": 2.5, "Z0_cm": NaN, "A0_cm2": 7.0}', "Z0_cm must be"),
    ('{"Y0_cm": 2.5, "Z0_cm": 3.5, "A0_cm2": "7"}', "A0_cm2 must be"),
    ('{"Y0_cm": 2.5, "Z0_cm": 3.5, "A0_cm2": 7.0, "V0_cm3": -1}', "V0_cm3 must be"),
    ('{"Y0_cm": 2.5, "Z0_cm": 3.5}', "missing A0_cm2"),
    ("[2.5, 3.5, 7.0]", "expected a JSON object"),
    ("{", "not valid JSON"),
])  # fmt: skip
def test_measurement_files_are_checked(tmp_path, text, words):
    from v2f.vision.io import read_measurement

    path = tmp_path / "m.json"
    path.write_text(text)
    with pytest.raises(InputError, match=words):
        read_measurement(path)


def test_a_measurement_file_is_read(tmp_path):
    from v2f.vision.io import read_measurement

    path = tmp_path / "m.json"
    path.write_text(json.dumps({"Y0_cm": 2.5, "Z0_cm": 3, "A0_cm2": 7.0, "orientation_deg": 12.0}))
    assert read_measurement(path) == {"Y0_cm": 2.5, "Z0_cm": 3.0, "A0_cm2": 7.0}


INTRINSICS = {"fx": 500.0, "fy": 500.0, "cx": 320.0, "cy": 240.0, "width": 640, "height": 480}


@pytest.mark.parametrize(("change", "words"), [
    ({"fx": math.nan}, "fx must be a finite number"),
    ({"cy": math.inf}, "cy must be a finite number"),
    ({"width": True}, "width must be"),
    ({"height": 480.5}, "whole numbers"),
    ({"fy": -1.0}, "fy -1 px is not a camera's focal length"),
    ({"fx": 1e-6}, "fx 1e-06 px is not a camera's focal length"),
    ({"fx": 1e9}, "fx 1e\\+09 px is not a camera's focal length"),
    ({"cx": 700.0}, "principal point"),
    ({"cy": -1.0}, "principal point"),
    ({"baseline_m": 0.0}, "baseline_m must lie in"),
    ({"depth_camera": "left", "extrinsics": {"left": {"camera_to_world": [[0.0] * 4] * 4}}}, "not a rigid transform"),
    ({"baseline_m": "0.12"}, "baseline_m must be"),
    ({"depth_camera": "left", "extrinsics": {"left": {"camera_to_world": [[1, 2]]}}}, "4x4"),
    ({"extrinsics": [1, 2]}, "extrinsics must be an object"),
])  # fmt: skip
def test_intrinsics_are_checked(tmp_path, change, words):
    from v2f.vision.io import read_intrinsics

    path = tmp_path / "k.json"
    path.write_text(json.dumps(INTRINSICS | change))  # json writes NaN and Infinity as Python reads them back
    with pytest.raises(InputError, match=words):
        read_intrinsics(path)


@pytest.mark.parametrize("reader", ["read_intrinsics", "read_measurement"])
def test_non_utf8_json_is_a_one_line_error(tmp_path, reader):
    import v2f.vision.io

    path = tmp_path / "bad.json"
    path.write_bytes(LATIN1)
    with pytest.raises(InputError, match=r"bad\.json: not UTF-8"):
        getattr(v2f.vision.io, reader)(path)


def _row(rollout_id: str) -> dict:
    """A row as the campaign writes one: its plan's rollout and a placed fruit."""
    import dataclasses

    from v2f.campaign.plan import CampaignConfig, plan
    from v2f.campaign.runner import RESULT_ROW

    rollout = plan(CampaignConfig(cultivars=("Ajwa",), hydrations=("Normal",), fruits_per_cell=1))[0]
    outcome = {k: 0.5 for k in RESULT_ROW.schema if k not in dataclasses.asdict(rollout)}
    flags = {"success": True, "damage": False, "slip": False, "drop": False, "probed": False, "mujoco_warnings": 0}
    return {**outcome, **dataclasses.asdict(rollout), "rollout_id": rollout_id, "outcome": "placed", **flags}


def test_report_reads_results_without_rewriting_them(tmp_path):
    from v2f.campaign.report import build_report
    from v2f.campaign.runner import RESULTS

    results = tmp_path / RESULTS
    results.write_text(json.dumps(_row("a")) + "\n" + json.dumps(_row("b")) + "\n" + '{"rollout_id": "c", "cu')
    before = results.read_bytes()
    html_path, _ = build_report(tmp_path)
    assert results.read_bytes() == before
    assert "2 rollouts" in html_path.read_text()


@pytest.mark.parametrize(("content", "words"), [
    (LATIN1, "not UTF-8"),
    (b'{"rollout_id": "a"}\n', "line 1: missing .*cultivar"),
    (b"[1, 2]\n", "line 1: expected an object, got list"),
])  # fmt: skip
def test_report_refuses_damaged_results(tmp_path, content, words):
    from v2f.campaign.report import build_report
    from v2f.campaign.runner import RESULTS

    (tmp_path / RESULTS).write_bytes(content)
    with pytest.raises(InputError, match=words):
        build_report(tmp_path)


def test_resume_cuts_a_torn_line_before_appending(tmp_path):
    from v2f.campaign.runner import append_result, cut_torn_line, read_results

    path = tmp_path / "results.jsonl"
    path.write_text(json.dumps(_row("a")) + "\n" + '{"rollout_id": "b"')
    cut_torn_line(path)
    append_result(path, _row("c"))
    assert [r["rollout_id"] for r in read_results(path)] == ["a", "c"]
