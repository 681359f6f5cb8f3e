"""Property tests of the file parsers (issue #16): any input either parses to valid values or raises InputError,
never another exception."""

from __future__ import annotations

import json
import math
import tempfile
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from v2f.errors import InputError
from v2f.lab.dataset import NUMERIC_COLUMNS, SCHEMA, TRUTH_PREFIX

SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])

json_scalars = st.one_of(st.none(), st.booleans(), st.integers(-(10**20), 10**20), st.floats(allow_nan=True),
                         st.text(max_size=8))  # fmt: skip
json_values = st.recursive(json_scalars, lambda inner: st.lists(inner, max_size=4)
                           | st.dictionaries(st.text(max_size=6), inner, max_size=4), max_leaves=12)  # fmt: skip


def on_disk(data: bytes) -> Path:
    with tempfile.NamedTemporaryFile(delete=False, suffix=".dat") as f:
        f.write(data)
    return Path(f.name)


def parse_or_input_error(read, data: bytes):
    """`read(path)` on a file holding `data`: its value, or None after an InputError; anything else fails."""
    path = on_disk(data)
    try:
        return read(path)
    except InputError as exc:
        assert "\n" not in str(exc)
        return None
    finally:
        path.unlink()


# --- dataset CSV ---------------------------------------------------------------------------------------------------

cells = st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr), st.integers(-5, 10**6).map(str),
                  st.sampled_from(["", " ", "Ajwa", "Barhi", "Sagai", "Dried", "Normal", "Moistened", "S1", "S2",
                                   "nan", "-inf", "1e308", "0.3", '"', "\ufeff"]),
                  st.text(max_size=5))  # fmt: skip
headers = st.one_of(st.just(list(SCHEMA)), st.permutations(list(SCHEMA)),
                    st.lists(st.sampled_from([*SCHEMA, "truth_mass_g", "x", ""]), max_size=14))  # fmt: skip


@st.composite
def csv_files(draw) -> bytes:
    if draw(st.booleans()):
        return draw(st.binary(max_size=200))
    header = draw(headers)
    rows = draw(st.lists(st.lists(cells, min_size=len(header), max_size=len(header) + 1), max_size=5))
    text = "\n".join(",".join(row) for row in [header, *rows])
    return (("\ufeff" if draw(st.booleans()) else "") + text).encode()


@SETTINGS
@given(csv_files())
def test_dataset_csv_parses_or_is_an_input_error(data):
    from v2f.lab.dataset import load_dataset

    frame = parse_or_input_error(load_dataset, data)
    if frame is not None:
        assert len(frame) > 0 and set(SCHEMA) <= set(frame.columns)
        numeric = [c for c in frame.columns if c in NUMERIC_COLUMNS or c.startswith(TRUTH_PREFIX)]
        assert np.isfinite(frame[numeric].to_numpy(float)).all()
        assert (frame[["Y0_cm", "Z0_cm", "A0_cm2", "V0_cm3", "eps_y"]] > 0).all().all()


# --- measurement JSON ----------------------------------------------------------------------------------------------

measurement_like = st.dictionaries(st.sampled_from(["Y0_cm", "Z0_cm", "A0_cm2", "V0_cm3", "other"]), json_values,
                                   max_size=5)  # fmt: skip
json_documents = st.one_of(measurement_like.map(json.dumps), json_values.map(json.dumps),
                           st.binary(max_size=60).map(lambda b: b.decode("latin-1")))  # fmt: skip


@SETTINGS
@given(json_documents, st.sampled_from(["utf-8", "latin-1", "utf-16"]))
@example('{"Y0_cm": -9223372036854775809}', "utf-8")  # below int64: numpy's isfinite raised a TypeError (found here)
@example('{"Y0_cm": 1' + "0" * 400 + "}", "utf-8")  # beyond any float
@example('{"Y0_cm": 1' + "0" * 5000 + "}", "utf-8")  # beyond Python's int-to-str limit: no repr in the message
def test_measurement_parses_or_is_an_input_error(text, encoding):
    from v2f.vision.io import read_measurement

    measured = parse_or_input_error(read_measurement, text.encode(encoding, errors="replace"))
    if measured is not None:
        assert {"Y0_cm", "Z0_cm", "A0_cm2"} <= set(measured) <= {"Y0_cm", "Z0_cm", "A0_cm2", "V0_cm3"}
        assert all(type(v) is float and math.isfinite(v) and v > 0 for v in measured.values())


# --- intrinsics JSON -----------------------------------------------------------------------------------------------

numbers = st.one_of(st.floats(allow_nan=True), st.integers(-10, 10**6), st.booleans(), st.none(), st.text(max_size=3))
intrinsics_like = st.fixed_dictionaries({k: numbers for k in ("fx", "fy", "cx", "cy", "width", "height")},
                                        optional={"baseline_m": numbers, "depth_camera": json_scalars,
                                                  "extrinsics": json_values})  # fmt: skip


@SETTINGS
@given(st.one_of(intrinsics_like.map(json.dumps), json_documents))
def test_intrinsics_parse_or_are_an_input_error(text):
    from v2f.vision.io import read_intrinsics

    k = parse_or_input_error(read_intrinsics, text.encode())
    if k is not None:
        assert all(math.isfinite(v) for v in (k.fx, k.fy, k.cx, k.cy)) and k.fx > 0 and k.fy > 0
        assert type(k.width) is int and type(k.height) is int and k.width > 0 and k.height > 0
        assert k.baseline_m is None or (math.isfinite(k.baseline_m) and k.baseline_m > 0)


def test_a_valid_intrinsics_file_still_parses(tmp_path):
    from v2f.vision.io import read_intrinsics

    pose = np.eye(4).tolist()
    path = tmp_path / "k.json"
    path.write_text(json.dumps({"fx": 500, "fy": 500.0, "cx": 320, "cy": 240, "width": 640, "height": 480.0,
                                "baseline_m": 0.12, "depth_camera": "left", "extrinsics": {"left": {"camera_to_world": pose}}}))  # fmt: skip
    k = read_intrinsics(path)
    assert (k.fx, k.width, k.height, k.baseline_m) == (500.0, 640, 480, 0.12)
    assert np.array_equal(k.camera_to_world, np.eye(4))
