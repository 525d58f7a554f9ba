"""Typed, validated parameter structures loaded from TOML.

Parameters are frozen dataclasses whose fields carry their unit, their constraint and
where the value comes from in ``dataclasses.field(metadata=...)``.  One checker,
:func:`check_params`, reads that metadata: the TOML loader runs it on every table it
builds, and a dataclass runs it from ``__post_init__``, so a value constructed in code is
refused exactly as the same value in a file, with the key's name and the reason (an
unknown key, a wrong type, a non-finite number or a value outside its constraint).
docs/parameters.md is generated from the same metadata (``papac params --markdown``), so
the documentation cannot drift from the code.

The constraint vocabulary (``check=``), applied to each number (each element of a
tuple), terms joined by ``&``:

* ``positive`` (> 0), ``nonneg`` (>= 0), ``unit`` ([0, 1]), ``any`` (no constraint);
* a bound, ``<= 0.02``, ``>= 10``, ``< 1`` or ``> 0``;
* an interval, ``(0, 0.02]``, ``[0, 1]`` ...;
* a bound by a sibling field, ``>= max_acceleration``: compared element by element when
  both are tuples.

``axes="xyz"`` names a tuple's elements in messages (``max_velocity[y]``) instead of
their indices.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import numbers
import operator
import re
import tomllib
import typing
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

T = TypeVar("T")


class ConfigError(ValueError):
    """A configuration value was refused; the message names the key and the reason."""


# ----------------------------------------------------------------- the check vocabulary

_OPS: dict[str, Callable[[float, float], bool]] = {
    "<": operator.lt,
    "<=": operator.le,
    ">": operator.gt,
    ">=": operator.ge,
}

# Named constraints, as the terms they stand for.
_NAMED: dict[str, str] = {"positive": "> 0", "nonneg": ">= 0", "unit": "[0, 1]", "any": ""}

_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_BOUND = re.compile(rf"^(<=|>=|<|>)\s*({_NUM}|[A-Za-z_]\w*)$")
_INTERVAL = re.compile(rf"^([\[(])\s*({_NUM})\s*,\s*({_NUM})\s*([\])])$")


@dataclasses.dataclass(frozen=True)
class _Rule:
    """One term of a check: every (op, bound) must hold; ``bound`` a number or a sibling field's name."""

    tests: tuple[tuple[str, float | str], ...]
    shown: str  # as the docs' constraint column shows it
    reason: str  # "must be ..." in a refusal (field bounds add the sibling's value)


@functools.cache
def _rules(check: str) -> tuple[_Rule, ...]:
    """Parse a ``check`` string; KeyError for a term outside the vocabulary."""
    rules = []
    for raw in check.split("&"):
        term = _NAMED.get(raw.strip(), raw.strip())
        if not term:
            continue
        if m := _INTERVAL.match(term):
            lo_b, lo, hi, hi_b = m.groups()
            tests = ((">=" if lo_b == "[" else ">", float(lo)), ("<=" if hi_b == "]" else "<", float(hi)))
            rules.append(_Rule(tests, term, f"must be within {term}"))
        elif m := _BOUND.match(term):
            op, bound = m.groups()
            ref: float | str = bound if bound[0].isalpha() or bound[0] == "_" else float(bound)
            rules.append(_Rule(((op, ref),), term, f"must be {term}"))
        else:
            raise KeyError(check)
    return tuple(rules)


def param(default: Any, unit: str, source: str, check: str = "any", doc: str = "", axes: str = "") -> Any:
    """Declare a parameter field: its default, unit, provenance and constraint (see the module doc)."""
    _rules(check)  # refuse an unknown constraint where it is declared
    meta = {"unit": unit, "source": source, "check": check, "doc": doc, "axes": axes}
    kw: dict[str, Any] = {"metadata": meta}
    if isinstance(default, (list, dict)):
        kw["default_factory"] = lambda: type(default)(default)
    else:
        kw["default"] = default
    return dataclasses.field(**kw)


# ----------------------------------------------------------------- types


def _label(key: str, i: int, axes: str) -> str:
    return f"{key}[{axes[i]}]" if i < len(axes) else f"{key}[{i}]"


def _number(key: str, value: Any, want: type) -> float | int:
    # bool is an int subclass in Python; a TOML `true` where a number belongs is an error.
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ConfigError(f"{key}: expected a number, got {type(value).__name__} {value!r}")
    if want is int and not isinstance(value, numbers.Integral):
        raise ConfigError(f"{key}: expected an integer, got {value!r}")
    if not math.isfinite(value):
        raise ConfigError(f"{key}: must be finite, got {value!r}")
    return want(value)


def _coerce(key: str, value: Any, hint: Any, axes: str = "") -> Any:
    """``value`` as the plain type ``hint`` names (float, int, bool, str, tuples of them), or ConfigError."""
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{key}: expected true or false, got {value!r}")
        return value
    if hint in (float, int):
        return _number(key, value, hint)
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(f"{key}: expected a string, got {value!r}")
        return value
    if typing.get_origin(hint) is tuple:
        args = typing.get_args(hint)
        if isinstance(value, (str, bytes, dict)) or not hasattr(value, "__iter__"):
            raise ConfigError(f"{key}: expected an array, got {type(value).__name__}")
        items = tuple(value)
        if len(args) == 2 and args[1] is Ellipsis:
            if not items:
                raise ConfigError(f"{key}: must not be empty")
            args = (args[0],) * len(items)
        elif len(items) != len(args):
            raise ConfigError(f"{key}: expected {len(args)} values, got {len(items)}")
        return tuple(_coerce(_label(key, i, axes), v, a) for i, (v, a) in enumerate(zip(items, args)))
    raise TypeError(f"unsupported parameter type {hint!r} at {key}")


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


# ----------------------------------------------------------------- the checker


def _check_values(cls: type, values: dict[str, Any], prefix: str) -> None:
    """Refuse (ConfigError) a leaf value of ``values`` (field name -> coerced value) outside its check."""
    for f in dataclasses.fields(cls):
        rules = _rules(f.metadata.get("check", "any"))
        if not rules:
            continue
        key = f"{prefix}.{f.name}" if prefix else f.name
        axes = f.metadata.get("axes", "")
        value = values[f.name]
        elements = list(enumerate(value)) if isinstance(value, tuple) else [(None, value)]
        for i, x in elements:
            if not isinstance(x, (int, float)) or isinstance(x, bool):
                continue
            where = key if i is None else _label(key, i, axes)
            for rule in rules:
                for op, bound in rule.tests:
                    reason = rule.reason
                    if isinstance(bound, str):
                        other = values[bound]
                        bound_key = bound
                        if isinstance(other, tuple) and i is not None:  # element by element
                            other, bound_key = other[i], _label(bound, i, axes)
                        reason = f"must be {op} {bound_key} = {other!r}"
                        bound = other
                    if not _OPS[op](x, bound):
                        raise ConfigError(f"{where}: {reason}, got {x!r}")


def check_params(obj: Any, prefix: str | None = None) -> None:
    """Validate and normalise the ``param`` fields of the dataclass instance ``obj``, in place.

    Call it from ``__post_init__``: each leaf field is coerced to its declared type (ints
    to float where a float is declared, any sequence to a tuple) and checked against its
    ``check``; ConfigError (a ValueError) names ``prefix.field`` (``prefix`` defaults to
    the class name) and the reason, as the TOML loader does for a file.  Nested dataclass
    fields must be instances of their class (they validated themselves).
    """
    cls = type(obj)
    prefix = cls.__name__ if prefix is None else prefix
    hints = _hints(cls)
    values: dict[str, Any] = {}
    for f in dataclasses.fields(obj):
        key = f"{prefix}.{f.name}" if prefix else f.name
        value, hint = getattr(obj, f.name), hints[f.name]
        if dataclasses.is_dataclass(hint):
            if not isinstance(value, hint):
                raise ConfigError(f"{key}: expected a {hint.__name__}, got {type(value).__name__}")
        elif "check" in f.metadata:
            value = _coerce(key, value, hint, f.metadata.get("axes", ""))
            object.__setattr__(obj, f.name, value)  # frozen: normalising is part of construction
        values[f.name] = value
    _check_values(cls, values, prefix)


# ----------------------------------------------------------------- the loader


def _convert(key: str, value: Any, hint: Any, axes: str, base: Any = None) -> Any:
    if dataclasses.is_dataclass(hint):
        if not isinstance(value, dict):
            raise ConfigError(f"{key}: expected a table, got {type(value).__name__}")
        return from_mapping(hint, value, key, base)
    if typing.get_origin(hint) is tuple and not isinstance(value, (list, tuple)):
        raise ConfigError(f"{key}: expected an array, got {type(value).__name__}")
    return _coerce(key, value, hint, axes)


def from_mapping(cls: type[T], data: dict[str, Any], prefix: str = "", base: T | None = None) -> T:
    """Build ``cls`` from a (TOML) mapping; missing keys keep the values of ``base``.

    ``base`` defaults to ``cls()``; nested tables override field by field, so a file that
    sets only ``[human.speed] C_v`` keeps every other human default.  The result passes
    :func:`check_params` under the dotted key names.
    """
    if base is None:
        base = cls()
    hints = _hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    kwargs: dict[str, Any] = {}
    for name, value in data.items():
        key = f"{prefix}.{name}" if prefix else name
        if name not in fields:
            known = ", ".join(sorted(fields))
            raise ConfigError(f"{key}: unknown key (known here: {known})")
        axes = fields[name].metadata.get("axes", "")
        kwargs[name] = _convert(key, value, hints[name], axes, getattr(base, name))
    values = {name: kwargs.get(name, getattr(base, name)) for name in fields}
    _check_values(cls, values, prefix)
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
        check = ", ".join(r.shown for r in _rules(m.get("check", "any")))
        rows.append(
            f"| `{key}` | {shown} | {m.get('unit', '')} | {check} | {m.get('source', '')} | {m.get('doc', '')} |"
        )
    return rows
