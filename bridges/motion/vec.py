"""The motion bridge's 3-vector: one type alias and one finite-vector check.

A ``Vec3`` is (x, y, z) in the table frame; its unit is the caller's (m, m/s, m/s^2).
A number here is an int or a float, never a bool or a string: a flag or a text where a
coordinate belongs is malformed input, not 1.0.
"""

from __future__ import annotations

import math
from typing import Any

Vec3 = tuple[float, float, float]

ZERO3: Vec3 = (0.0, 0.0, 0.0)


def as_number(x: Any) -> float:
    """``x`` as a float (maybe non-finite); TypeError for a bool or a string, ValueError if float() refuses it."""
    if isinstance(x, (bool, str, bytes)):
        raise TypeError(f"not a number: {x!r}")
    return float(x)


def as_vec3(x: Any) -> Vec3 | None:
    """``x`` as three floats (maybe non-finite), or None if it is not three numbers."""
    if isinstance(x, (str, bytes)) or x is None:
        return None
    try:
        if len(x) != 3:
            return None
        return (as_number(x[0]), as_number(x[1]), as_number(x[2]))
    except (TypeError, ValueError, OverflowError, IndexError, KeyError):
        return None


def is_finite3(v: Vec3) -> bool:
    """Whether all three components of ``v`` are finite."""
    return math.isfinite(v[0]) and math.isfinite(v[1]) and math.isfinite(v[2])


def finite_vec3(x: Any) -> Vec3 | None:
    """``x`` as three finite floats, or None if it is not."""
    v = as_vec3(x)
    return v if v is not None and is_finite3(v) else None


def check_vec3(name: str, value: Any) -> Vec3:
    """``value`` as three finite floats, or ValueError naming ``name``.

    For validating a setpoint or a state before touching any state of one's own.
    """
    v = as_vec3(value)
    if v is None:
        raise ValueError(f"{name} must be 3 numbers (x, y, z), got {value!r}")
    if not is_finite3(v):
        raise ValueError(f"{name} must be finite, got {v!r}")
    return v
