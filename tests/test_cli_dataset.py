"""The dataset commands, and every bad input named in one line with exit status 2 and no partial output."""

import json

import pytest

from v2f.cli import main


@pytest.fixture(scope="module")
def good_csv(tmp_path_factory):
    path = tmp_path_factory.mktemp("data") / "lab.csv"
    assert main(["dataset", "make", "--n", "30", "--seed", "4", "--out", str(path), "--quiet"]) == 0
    return path


def run_error(capsys, argv):
    code = main(argv)
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert err.startswith("v2f: error: ")
    assert len(err.splitlines()) == 1
    assert "Traceback" not in err
    return err


def test_make_validate_describe(good_csv, capsys):
    meta = json.loads(good_csv.with_suffix(".csv.meta.json").read_text())
    assert meta["seed"] == 4 and meta["n"] == 30
    assert main(["dataset", "validate", str(good_csv)]) == 0
    assert "valid, 30 samples" in capsys.readouterr().out
    assert main(["dataset", "describe", str(good_csv), "--json"]) == 0
    groups = json.loads(capsys.readouterr().out)
    assert sum(g["n"] for g in groups) == 30


def test_plot_curve_marks_points(tmp_path, capsys):
    png, csv_path = tmp_path / "c.png", tmp_path / "c.csv"
    assert (
        main(["dataset", "plot-curve", "--seed", "4", "--sample", "1", "--out", str(png), "--save-csv", str(csv_path)])
        == 0
    )
    first = json.loads(capsys.readouterr().out)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert first["linear_limit"]["D_mm"] < first["bioyield"]["D_mm"] < first["rupture"]["D_mm"]
    assert main(["dataset", "plot-curve", "--curve", str(csv_path), "--out", str(tmp_path / "d.png")]) == 0
    again = json.loads(capsys.readouterr().out)
    assert again["bioyield"]["D_mm"] == pytest.approx(first["bioyield"]["D_mm"], rel=1e-3)


def _rewrite(good_csv, tmp_path, edit):
    lines = good_csv.read_text().splitlines()
    header = lines[0].split(",")
    rows = [line.split(",") for line in lines[1:]]
    edit(header, rows)
    path = tmp_path / "bad.csv"
    path.write_text("\n".join(",".join(r) for r in [header, *rows]) + "\n")
    return path, header


def _set(column, value, row=2):
    def edit(header, rows):
        rows[row][header.index(column)] = value

    return edit


@pytest.mark.parametrize(
    ("edit", "expected"),
    [
        (lambda h, r: h.__setitem__(h.index("Y0_cm"), "Y0"), "missing column(s) Y0_cm"),
        (_set("A0_cm2", "abc"), "line 4, column A0_cm2: not a number ('abc')"),
        (_set("E_kPa", "nan"), "line 4, column E_kPa: not a finite number"),
        (_set("stress_y_kPa", "inf"), "column stress_y_kPa: not a finite number"),
        (_set("Y0_cm", "0"), "line 4, column Y0_cm: must be positive"),
        (_set("Z0_cm", "-2.1"), "line 4, column Z0_cm: must be positive"),
        (_set("date_type", "Medjool"), "line 4, column date_type: unknown label 'Medjool'"),
        (_set("hydration_state", "Wet"), "column hydration_state: unknown label 'Wet'"),
        (_set("nu", "0.7"), "column nu: Poisson ratio must lie in (0, 0.5)"),
    ],
)
def test_bad_dataset_cells(good_csv, tmp_path, capsys, edit, expected):
    path, _ = _rewrite(good_csv, tmp_path, edit)
    err = run_error(capsys, ["dataset", "validate", str(path)])
    assert str(path) in err
    assert expected in err


def test_empty_and_missing_files(tmp_path, capsys):
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    assert "empty file" in run_error(capsys, ["dataset", "validate", str(empty)])
    header_only = tmp_path / "header.csv"
    header_only.write_text(
        "sample_id,date_type,hydration_state,Y0_cm,Z0_cm,A0_cm2,V0_cm3,eps_y,E_kPa,nu,stress_y_kPa\n"
    )
    assert "no data rows" in run_error(capsys, ["dataset", "describe", str(header_only)])
    assert "no such dataset CSV file" in run_error(capsys, ["dataset", "validate", str(tmp_path / "nope.csv")])


def test_curve_without_bioyield(tmp_path, capsys):
    curve = tmp_path / "rising.csv"
    rows = ["time_s,force_N,deformation_mm"] + [
        f"{i * 0.01:.2f},{(i * 0.002) ** 1.5:.5f},{i * 0.002:.4f}" for i in range(200)
    ]
    curve.write_text("\n".join(rows) + "\n")
    out = tmp_path / "fig.png"
    err = run_error(capsys, ["dataset", "plot-curve", "--curve", str(curve), "--out", str(out)])
    assert "no bioyield point" in err and str(curve) in err
    assert not out.exists()


def test_bad_options_leave_no_output(tmp_path, capsys):
    out = tmp_path / "x.csv"
    assert "--n" in run_error(capsys, ["dataset", "make", "--n", "0", "--out", str(out)])
    assert "--set" in run_error(capsys, ["dataset", "make", "--n", "2", "--out", str(out), "--set", "warp=9"])
    assert "expected a number" in run_error(
        capsys, ["dataset", "make", "--n", "2", "--out", str(out), "--set", "speed_mm_per_min=fast"]
    )
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []
