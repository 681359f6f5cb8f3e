"""The one way a file's contents are declared and checked: every JSON file the project reads or writes is a `Format`
(its name, version and schema), readers validate against it before use and writers write through it.

A schema is a nested value: a dict maps each key to its schema (no other key allowed; a key is required unless its
schema is `optional(...)`), a list `[item]` is a list of any length, `mapping(keys, values)` a dict of free keys,
`nullable(s)` is null or `s`, and a callable checks one value and returns None or what is wrong. `check(value,
schema, where)` raises one InputError naming the file and the field. `of_dataclass` derives the types and shapes of
a dataclass's fields from its annotations; its own validation then checks their ranges.

Every `Format` registers itself in `FORMATS`, so the contract tests find every format a command writes
and refuse a file that has none (tests/test_file_formats.py).
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
import types
import typing
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from v2f.errors import InputError
from v2f.io import atomic_write_json, json_text, read_json

Check = Callable[[Any], str | None]
HEX64 = re.compile(r"[0-9a-f]{64}")


def number(low: float = -math.inf, high: float = math.inf, low_open: bool = False) -> Check:
    """A finite number (not a bool) in [low, high], or (low, high] when `low_open`."""

    def check_number(v: Any) -> str | None:
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            return f"expected a finite number, got {v!r}"
        if v < low or v > high or (low_open and v == low):
            return f"expected a number in {'(' if low_open else '['}{low:g}, {high:g}], got {v!r}"
        return None

    return check_number


def integer(low: int, high: int) -> Check:
    def check_integer(v: Any) -> str | None:
        if isinstance(v, bool) or not isinstance(v, int) or not low <= v <= high:
            return f"expected a whole number in [{low}, {high}], got {v!r}"
        return None

    return check_integer


def one_of(*choices: Any) -> Check:
    return lambda v: None if v in choices else f"expected one of {', '.join(map(repr, choices))}, got {v!r}"


def exactly(expected: Any) -> Check:
    return lambda v: None if v == expected else f"expected {expected!r}"


def text(v: Any) -> str | None:
    return None if isinstance(v, str) else f"expected a string, got {v!r}"


def boolean(v: Any) -> str | None:
    return None if isinstance(v, bool) else f"expected true or false, got {v!r}"


def sha256_hex(v: Any) -> str | None:
    return None if isinstance(v, str) and HEX64.fullmatch(v) else f"expected a sha256 hex digest, got {v!r}"


def sized(item: Check, low: int, high: int) -> Check:
    """A list of `low` to `high` values, each passing `item`."""

    def check_list(v: Any) -> str | None:
        if not isinstance(v, list) or not low <= len(v) <= high:
            return f"expected a list of {low} to {high} values"
        return next((f"[{i}]: {p}" for i, x in enumerate(v) if (p := item(x))), None)

    return check_list


class _Wrapper:
    def __init__(self, schema: Any):
        self.schema = schema


class optional(_Wrapper):
    """A key that may be absent; when present its value passes `schema`."""


class nullable(_Wrapper):
    """null, or a value passing `schema`."""


class mapping:
    """A dict of any keys passing `keys`, each value passing the schema `values`."""

    def __init__(self, keys: Check, values: Any):
        self.keys, self.values = keys, values


FINITE = number()
MAYBE_NUMBER = nullable(FINITE)  # json_text writes a NaN (a check that could not be made) as null


def check(value: Any, schema: Any, where: str) -> None:
    """Raise InputError `where: what is wrong` at the first value that does not fit the schema."""
    if isinstance(schema, nullable):
        if value is not None:
            check(value, schema.schema, where)
    elif isinstance(schema, dict):
        if not isinstance(value, dict):
            raise InputError(f"{where}: expected an object, got {type(value).__name__}")
        required = {k for k, sub in schema.items() if not isinstance(sub, optional)}
        missing, extra = sorted(required - value.keys()), sorted(value.keys() - schema.keys())
        if missing or extra:
            parts = [f"missing {', '.join(missing)}" if missing else "", f"unknown {', '.join(extra)}" if extra else ""]
            raise InputError(f"{where}: {'; '.join(p for p in parts if p)}")
        for key, sub in schema.items():
            if key in value:
                check(value[key], sub.schema if isinstance(sub, optional) else sub, f"{where}: {key}")
    elif isinstance(schema, mapping):
        if not isinstance(value, dict):
            raise InputError(f"{where}: expected an object, got {type(value).__name__}")
        for key, item in value.items():
            if problem := schema.keys(key):
                raise InputError(f"{where}: key {key!r}: {problem}")
            check(item, schema.values, f"{where}: {key}")
    elif isinstance(schema, list):
        if not isinstance(value, list):
            raise InputError(f"{where}: expected a list, got {type(value).__name__}")
        for i, item in enumerate(value):
            check(item, schema[0], f"{where}[{i}]")
    elif problem := schema(value):
        raise InputError(f"{where}: {problem}")


def of_type(hint: Any) -> Any:
    """The schema of a JSON value of the annotation `hint` (as `json_text` writes it: tuples as lists, NaN as
    null, so every float may be null)."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if hint is bool:
        return boolean
    if hint is int:
        return integer(-(2**63), 2**63)
    if hint is float:
        return MAYBE_NUMBER
    if hint is str:
        return text
    if dataclasses.is_dataclass(hint):
        return of_dataclass(hint)
    if origin in (types.UnionType, typing.Union):
        inner = [a for a in args if a is not type(None)]
        schema = of_type(inner[0]) if len(inner) == 1 else _any_of([of_type(a) for a in inner])
        return nullable(schema) if len(inner) < len(args) else schema
    if origin in (list, tuple):
        items = [a for a in args if a is not Ellipsis]
        if origin is tuple and len(items) > 1 and Ellipsis not in args:
            return _tuple_of([of_type(a) for a in items])
        return [of_type(items[0])] if items else [json_value]
    if origin is dict:
        return mapping(text, of_type(args[1]))
    if hint is dict:  # a free-form record (a feature row, a config's fields): any JSON with finite numbers
        return mapping(text, json_value)
    if hint is Any or hint is object:
        return json_value
    raise TypeError(f"no schema for the annotation {hint!r}")


def of_dataclass(cls: type, exclude: tuple[str, ...] = (), omit_none: bool = False, **fields: Any) -> dict:
    """The schema of `dataclasses.asdict(cls(...))` read back from JSON: each field by its annotation, or by
    `fields[name]` where given (a range, a closed set); `exclude` names fields that are not written, and with
    `omit_none` a field that may be None is left out when it is (optional, never null)."""
    hints = typing.get_type_hints(cls)
    schema = {}
    for f in dataclasses.fields(cls):
        if f.name in exclude:
            continue
        sub = fields[f.name] if f.name in fields else of_type(hints[f.name])
        schema[f.name] = optional(sub.schema) if omit_none and isinstance(sub, nullable) else sub
    return schema


def _any_of(schemas: list[Any]) -> Check:
    def check_any(v: Any) -> str | None:
        problems = []
        for schema in schemas:
            try:
                check(v, schema, "")
                return None
            except InputError as exc:
                problems.append(str(exc).removeprefix(": "))
        return " or ".join(problems)

    return check_any


def _tuple_of(schemas: list[Any]) -> Check:
    def check_tuple(v: Any) -> str | None:
        if not isinstance(v, list) or len(v) != len(schemas):
            return f"expected a list of {len(schemas)} values"
        return _items(v, schemas)

    return check_tuple


def _items(values: list, schemas: list[Any]) -> str | None:
    for i, (value, schema) in enumerate(zip(values, schemas, strict=True)):
        try:
            check(value, schema, f"[{i}]")
        except InputError as exc:
            return str(exc)
    return None


def json_value(v: Any) -> str | None:
    """Any JSON value whose numbers are finite."""
    if isinstance(v, bool) or v is None or isinstance(v, str):
        return None
    if isinstance(v, int | float):
        return FINITE(v)
    if isinstance(v, list):
        return next((p for x in v if (p := json_value(x))), None)
    if isinstance(v, dict):
        return next((p for k, x in v.items() if (p := text(k) or json_value(x))), None)
    return f"not a JSON value: {type(v).__name__}"


# --- formats --------------------------------------------------------------------------------------------------

FORMATS: dict[str, Format] = {}  # description -> the format (several may share a file name: metadata.json)


@dataclass(frozen=True)
class Format:
    """One file format: `file` names it, `version` is written under `version_key` and compared before the schema, and
    `schema` (which leaves `version_key` out) checks the rest."""

    file: str
    version: str | None
    schema: Any
    description: str
    version_key: str = "format"

    def __post_init__(self) -> None:
        if self.description in FORMATS:
            raise RuntimeError(f"two formats declared as {self.description!r}")
        FORMATS[self.description] = self

    def validate(self, value: Any, where: str) -> Any:
        """`value` when it fits this format; else InputError naming `where` and the first fault."""
        if not isinstance(value, dict):
            raise InputError(f"{where}: expected an object, got {type(value).__name__}")
        if self.version is not None:
            found = value.get(self.version_key)
            if found != self.version:
                raise InputError(
                    f"{where}: not a {self.description} of format {self.version} ({self.version_key} is {found!r:.60})"
                )
            value = {k: v for k, v in value.items() if k != self.version_key}
        check(value, self.schema, str(where))
        return value

    def stamped(self, value: dict) -> dict:
        return value if self.version is None else {self.version_key: self.version, **value}

    def read(self, path: Path) -> dict:
        """The file at `path`, validated; its version key left out."""
        return self.validate(read_json(Path(path), self.description), str(path))

    def write(self, path: Path, value: dict) -> None:
        """Write `value` (without the version key) atomically, after it passed the schema as it will be read."""
        stamped = self.stamped(value)
        self.validate(json.loads(json_text(stamped)), f"{path} (as written)")
        atomic_write_json(Path(path), stamped)
