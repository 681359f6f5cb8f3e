"""Typed configuration: dataclasses filled from a TOML table, then from `--set key=value` overrides.

One convention for every config class: it checks itself in `__post_init__`, so an instance is valid however it was
made (TOML, `--set`, code, `dataclasses.replace`). Its messages name the section; `build_config` puts the file or
option in front."""

from __future__ import annotations

import dataclasses
import difflib
import math
import tomllib
import typing
from pathlib import Path
from typing import Any, TypeVar

from v2f.errors import InputError, Refusal
from v2f.io import read_text

T = TypeVar("T")

# Every section a V2F TOML file may hold (one file can describe a whole cell and its episode); any other is a typo,
# refused rather than ignored, so that `[envelop]` never silently keeps the default envelope.
KNOWN_SECTIONS = (
    "ablation",
    "camera",
    "campaign",
    "controller",
    "envelope",
    "gripper",
    "lab",
    "loadcell",
    "robot",
    "safety",
    "scene",
    "task",
    "vision",
)


def _nearest(name: str, known) -> str:
    """' (did you mean X?)' for the closest known name, or '' when none is close."""
    close = difflib.get_close_matches(name, list(known), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _coerce(value: Any, kind: Any, where: str) -> Any:
    if kind is bool:
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.lower() in ("true", "false", "1", "0", "yes", "no"):
            return value.lower() in ("true", "1", "yes")
        raise InputError(f"{where}: expected true or false, got {value!r}")
    if kind in (int, float):
        if isinstance(value, bool):  # a bool is an int to Python, never a number to a user
            raise InputError(f"{where}: expected a number, got {value!r}")
        try:
            number = float(value)
        except (TypeError, ValueError):
            raise InputError(f"{where}: expected a number, got {value!r}") from None
        if not math.isfinite(number):
            raise InputError(f"{where}: expected a finite number, got {value!r}")
        number += 0.0  # -0 is 0: numpy refuses a scale of -0.0 as negative
        if kind is int:
            if number != int(number):
                raise InputError(f"{where}: expected a whole number, got {value!r}")
            return int(number)
        return number
    if kind is str:
        return str(value)
    origin = typing.get_origin(kind)
    if origin is tuple:
        if not isinstance(value, str | list | tuple):
            raise InputError(f"{where}: expected a list, got {value!r}")
        items = value.split(",") if isinstance(value, str) else list(value)
        args = typing.get_args(kind)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(v, args[0], where) for v in items)
        if len(items) != len(args):
            raise InputError(f"{where}: expected {len(args)} values, got {len(items)}")
        return tuple(_coerce(v, k, where) for v, k in zip(items, args, strict=True))
    return value


MAX_SEED = 2**53  # every seed stays exact through a float (TOML, --set and JSON numbers may be floats)


def ranged(where: str, value: Any, kind: type, low: float, high: float, low_open: bool = False) -> Any:
    """`value` as a finite `kind` (int or float) in [low, high] (low excluded when `low_open`); else one
    InputError naming `where`."""
    interval = f"{'(' if low_open else '['}{low:g}, {high:g}]"
    number = _coerce(value, kind, where)
    if not (low < number if low_open else low <= number) or not number <= high:
        raise InputError(f"{where}: expected a {'whole ' if kind is int else ''}number in {interval}, got {value!r}")
    return number


def build_config(
    cls: type[T], table: dict[str, Any] | None = None, overrides: list[str] | None = None, source: str = "config"
) -> T:
    """Build `cls` from a TOML table and `key=value` overrides; unknown keys and bad values raise InputError."""
    hints = typing.get_type_hints(cls)
    fields = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    values: dict[str, Any] = {}
    for key, value in (table or {}).items():
        if key not in fields:
            hint = _nearest(key, fields) or f" (known: {', '.join(sorted(fields))})"
            raise InputError(f"{source}: unknown key {key!r}{hint}")
        values[key] = _coerce(value, hints[key], f"{source}: {key}")
    for item in overrides or []:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or key not in fields:
            raise InputError(f"--set {item!r}: expected KEY=VALUE with KEY one of {', '.join(sorted(fields))}")
        values[key] = _coerce(value.strip(), hints[key], f"--set {key}")
    try:
        return cls(**values)  # every config class validates itself in __post_init__
    except (InputError, Refusal) as exc:
        raise type(exc)(f"{source}: {exc}") from None


def read_toml_table(path: Path | None, section: str, required: bool = False) -> dict[str, Any]:
    """The `[section]` table of a TOML file (empty when no file is given; an error when `required` and absent)."""
    if path is None:
        return {}
    text = read_text(Path(path), "TOML")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML ({exc})") from None
    except RecursionError:
        raise InputError(f"{path}: not valid TOML (nested too deeply)") from None
    for name in data:
        if name not in KNOWN_SECTIONS:
            raise InputError(f"{path}: unknown section [{name}]{_nearest(name, KNOWN_SECTIONS)}")
    if required and section not in data:
        raise InputError(f"{path}: needs a [{section}] table")
    table = data.get(section, {})
    if not isinstance(table, dict):
        raise InputError(f"{path}: [{section}] must be a table")
    return table


def build_sections(defaults: dict[str, Any], path: Path | None, overrides: list[str] | None) -> dict[str, Any]:
    """Several typed sections at once: each default instance, then its `[name]` TOML table, then the
    `name.key=value` overrides; an override naming no section is an InputError."""
    per_section: dict[str, list[str]] = {name: [] for name in defaults}
    for item in overrides or []:
        section, dot, rest = item.partition(".")
        if not dot or section not in defaults:
            raise InputError(f"--set {item!r}: expected SECTION.KEY=VALUE with SECTION one of {', '.join(defaults)}")
        per_section[section].append(rest)
    source = str(path) if path else "config"
    return {
        name: build_config(
            type(value), dataclasses.asdict(value) | read_toml_table(path, name), per_section[name], source
        )
        for name, value in defaults.items()
    }
