"""Angle helpers: all angles are exocentric, radians from the table's +x axis."""

from __future__ import annotations

import math

_TWO_PI = 2.0 * math.pi


def wrap(a: float) -> float:
    """Wrap an angle difference to (-pi, pi] (rad)."""
    a = math.fmod(a + math.pi, _TWO_PI)
    if a <= 0.0:
        a += _TWO_PI
    return a - math.pi
