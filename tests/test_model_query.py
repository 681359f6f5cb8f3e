"""The one-fruit query of `v2f predict` (model.query) and the alpha ablation's plan (model.ablation_plan)."""

import json

import pandas as pd
import pytest

from v2f.errors import InputError
from v2f.model.ablation_plan import ablation_plan
from v2f.model.eps_prior import eps_y_prior
from v2f.model.query import query_row
from v2f.vision.io import read_measurement

PRIOR = {"by_group": {"Ajwa/Normal": 7.5}, "by_cultivar": {"Ajwa": 8.0, "Barhi": 9.0}}


def test_eps_y_prior_is_the_median_per_group_and_per_cultivar():
    frame = pd.DataFrame({"date_type": ["Ajwa", "Ajwa", "Ajwa", "Barhi"],
                          "hydration_state": ["Normal", "Normal", "Dried", "Normal"],
                          "eps_y": [1.0, 3.0, 10.0, 5.0]})  # fmt: skip
    assert eps_y_prior(frame) == {"by_group": {"Ajwa/Dried": 10.0, "Ajwa/Normal": 2.0, "Barhi/Normal": 5.0},
                                  "by_cultivar": {"Ajwa": 3.0, "Barhi": 5.0}, "all": 4.0}  # fmt: skip


def test_row_from_sizes_gets_the_paper_volume_and_the_group_prior():
    row = query_row("Ajwa", "Normal", None, 2.5, 4.0, 6.0, None, PRIOR)
    assert row == {"date_type": "Ajwa", "hydration_state": "Normal", "Y0_cm": 2.5, "Z0_cm": 4.0, "A0_cm2": 6.0,
                   "V0_cm3": pytest.approx(10.0), "eps_y": 7.5}  # fmt: skip


def test_row_falls_back_to_the_cultivar_prior_and_takes_a_given_strain():
    assert query_row("Barhi", "Dried", None, 2.0, 3.0, 4.0, None, PRIOR)["eps_y"] == 9.0
    assert query_row("Barhi", "Dried", None, 2.0, 3.0, 4.0, 6.5, None)["eps_y"] == 6.5


def test_row_from_a_measurement_keeps_its_volume(tmp_path):
    path = tmp_path / "m.json"
    path.write_text(json.dumps({"Y0_cm": 2.0, "Z0_cm": 3.0, "A0_cm2": 4.5, "V0_cm3": 5.0, "score": 0.9}))
    row = query_row("Ajwa", "Normal", read_measurement(path), None, None, None, None, PRIOR)
    assert (row["Y0_cm"], row["Z0_cm"], row["A0_cm2"], row["V0_cm3"]) == (2.0, 3.0, 4.5, 5.0)
    assert "score" not in row


@pytest.mark.parametrize(("text", "message"), [("{", "not valid JSON"), ('{"Y0_cm": 2, "Z0_cm": 3}', "missing A0_cm2"),
                                               ('{"Y0_cm": 2, "Z0_cm": 3, "A0_cm2": -1}', "A0_cm2 must be a positive")])  # fmt: skip
def test_bad_measurement_files_name_the_file_and_the_size(tmp_path, text, message):
    path = tmp_path / "m.json"
    path.write_text(text)
    with pytest.raises(InputError, match=message):
        read_measurement(path)


@pytest.mark.parametrize(("args", "message"), [
    (("Foo", "Normal", None, 2.0, 3.0, 4.0, None), "--cultivar: unknown cultivar 'Foo'"),
    (("Ajwa", "Wet", None, 2.0, 3.0, 4.0, None), "--hydration: unknown hydration state 'Wet'"),
    (("Ajwa", "Normal", None, 2.0, None, None, None), "--z0, --a0: required without --measurement"),
    (("Ajwa", "Normal", None, 2.0, float("inf"), 4.0, None), "Z0_cm: must be a positive finite number"),
    (("Ajwa", "Normal", None, 2.0, 3.0, 4.0, 0.0), "--eps-y: must be a positive percentage"),
])  # fmt: skip
def test_bad_query_inputs_name_the_flag(args, message):
    with pytest.raises(InputError, match=message):
        query_row(*args, PRIOR)


def test_ablation_plan_defaults_then_table_then_flags(tmp_path):
    plan = ablation_plan(None, None, None, None, None)
    assert plan.alphas == [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]
    assert (plan.seeds, plan.members) == ([0, 1, 2], 1)
    config = tmp_path / "ablation.toml"
    config.write_text("[ablation]\nalphas = [0, 0.5]\nseeds = 2\nseed = 10\nmembers = 3\n")
    plan = ablation_plan(config, None, None, None, None)
    assert (plan.alphas, plan.seeds, plan.members) == ([0.0, 0.5], [10, 11], 3)
    plan = ablation_plan(config, "0.25", 1, 2, 4)
    assert (plan.alphas, plan.seeds, plan.members) == ([0.25], [4], 2)


@pytest.mark.parametrize(("alphas", "seeds", "message"), [("0,2", None, r"--alphas: expected a number in \[0, 1\]"),
                                                          ("a", None, "--alphas: expected a number"),
                                                          (",", None, "--alphas: expected comma-separated numbers"),
                                                          ("0.1,,0.2", None, "without empty items"),
                                                          (None, 0, r"--seeds: expected a whole number in \[1, 100\]")])  # fmt: skip
def test_bad_ablation_flags(alphas, seeds, message):
    with pytest.raises(InputError, match=message):
        ablation_plan(None, alphas, seeds, None, None)


def test_unknown_ablation_keys_name_the_file(tmp_path):
    config = tmp_path / "ablation.toml"
    config.write_text("[ablation]\nalpha = 0.2\n")
    with pytest.raises(InputError, match=r"ablation\.toml: unknown \[ablation\] keys alpha"):
        ablation_plan(config, None, None, None, None)
