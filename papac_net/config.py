"""Typed, validated parameter structures loaded from TOML.

Parameters are frozen dataclasses whose fields carry their unit, their constraint and
where the value comes from in ``dataclasses.field(metadata=...)``.  The loader walks a
TOML table against such a class and refuses, with the dotted key's name and the reason,
an unknown key, a wrong type, a non-finite number or a value outside its constraint.
docs/parameters.md is generated from the same metadata (``papac params --markdown``), so
the documentation cannot drift from the code.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import typing
from pathlib import Path
from typing import Any, Callable, TypeVar

T = TypeVar("T")


class ConfigError(ValueError):
    """A configuration value was refused; the message names the key and the reason."""


# Constraint name -> (predicate, human-readable reason when it fails).
_CHECKS: dict[str, tuple[Callable[[float], bool], str]] = {
    "positive": (lambda x: x > 0, "must be > 0"),
    "nonneg": (lambda x: x >= 0, "must be >= 0"),
    "unit": (lambda x: 0 <= x <= 1, "must be within [0, 1]"),
    "any": (lambda x: True, ""),
}


def param(default: Any, unit: str, source: str, check: str = "any", doc: str = "") -> Any:
    """Declare a parameter field: its default, unit, provenance and constraint."""
    if check not in _CHECKS:
        raise KeyError(check)
    kw: dict[str, Any] = {"metadata": {"unit": unit, "source": source, "check": check, "doc": doc}}
    if isinstance(default, (list, dict)):
        kw["default_factory"] = lambda: type(default)(default)
    else:
        kw["default"] = default
    return dataclasses.field(**kw)


def _check_number(key: str, value: Any, want: type, check: str) -> float | int:
    # bool is an int subclass in Python; a TOML `true` where a number belongs is an error.
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{key}: expected a number, got {type(value).__name__} {value!r}")
    if want is int and not isinstance(value, int):
        raise ConfigError(f"{key}: expected an integer, got {value!r}")
    if not math.isfinite(value):
        raise ConfigError(f"{key}: must be finite, got {value!r}")
    ok, reason = _CHECKS[check]
    if not ok(value):
        raise ConfigError(f"{key}: {reason}, got {value!r}")
    return want(value)


def _convert(key: str, value: Any, hint: Any, check: str, base: Any = None) -> Any:
    origin = typing.get_origin(hint)
    if dataclasses.is_dataclass(hint):
        if not isinstance(value, dict):
            raise ConfigError(f"{key}: expected a table, got {type(value).__name__}")
        return from_mapping(hint, value, key, base)
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{key}: expected true or false, got {value!r}")
        return value
    if hint in (float, int):
        return _check_number(key, value, hint, check)
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(f"{key}: expected a string, got {value!r}")
        return value
    if origin is tuple:
        args = typing.get_args(hint)
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{key}: expected an array, got {type(value).__name__}")
        if len(args) == 2 and args[1] is Ellipsis:
            if not value:
                raise ConfigError(f"{key}: must not be empty")
            return tuple(_convert(f"{key}[{i}]", v, args[0], check) for i, v in enumerate(value))
        if len(value) != len(args):
            raise ConfigError(f"{key}: expected {len(args)} values, got {len(value)}")
        return tuple(_convert(f"{key}[{i}]", v, a, check) for i, (v, a) in enumerate(zip(value, args)))
    raise TypeError(f"unsupported parameter type {hint!r} at {key}")


def from_mapping(cls: type[T], data: dict[str, Any], prefix: str = "", base: T | None = None) -> T:
    """Build ``cls`` from a (TOML) mapping; missing keys keep the values of ``base``.

    ``base`` defaults to ``cls()``; nested tables override field by field, so a file that
    sets only ``[human.speed] C_v`` keeps every other human default.
    """
    if base is None:
        base = cls()
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    kwargs: dict[str, Any] = {}
    for name, value in data.items():
        key = f"{prefix}.{name}" if prefix else name
        if name not in fields:
            known = ", ".join(sorted(fields))
            raise ConfigError(f"{key}: unknown key (known here: {known})")
        check = fields[name].metadata.get("check", "any")
        kwargs[name] = _convert(key, value, hints[name], check, getattr(base, name))
    try:
        obj = dataclasses.replace(base, **kwargs)  # type: ignore[type-var]
    except ConfigError:
        raise
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{prefix or cls.__name__}: {exc}") from None
    return obj


def load_toml(cls: type[T], path: str | Path | None) -> T:
    """Load ``cls`` from a TOML file (``None``: the defaults), refusing bad input clearly."""
    if path is None:
        return cls()
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"{p}: no such file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: not valid TOML: {exc}") from None
    try:
        return from_mapping(cls, data)
    except ConfigError as exc:
        raise ConfigError(f"{p}: {exc}") from None


def markdown_table(obj: Any, prefix: str = "") -> list[str]:
    """Rows ``| key | default | unit | constraint | source | meaning |`` for every leaf field
    of the dataclass instance ``obj`` (its values are shown as the defaults)."""
    rows: list[str] = []
    for f in dataclasses.fields(obj):
        key = f"{prefix}.{f.name}" if prefix else f.name
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            rows.extend(markdown_table(value, key))
            continue
        m = f.metadata
        if isinstance(value, bool):
            shown = "true" if value else "false"
        elif isinstance(value, tuple):
            shown = "[" + ", ".join(f"{v:g}" if isinstance(v, float) else str(v) for v in value) + "]"
        elif isinstance(value, float):
            shown = f"{value:g}"
        else:
            shown = str(value)
        check = {"any": "", "positive": "> 0", "nonneg": ">= 0", "unit": "[0, 1]"}[m.get("check", "any")]
        rows.append(f"| `{key}` | {shown} | {m.get('unit', '')} | {check} | {m.get('source', '')} | {m.get('doc', '')} |")
    return rows
