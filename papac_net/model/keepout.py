"""Keep-out zones: where the agent's own hand cannot go, and the way round them.

Not in the paper, whose hand has no body.  A robot arm on the table has one: a UR5e with
its tool pointing down cannot put the tool point near its own base's vertical axis
(nearer than 0.13 m, and slowly within ~0.3 m, where the shoulder pan's speed limit caps
the speed across it), and between the base and the edge the arm stands at is the arm
itself.  The motion bridge describes that zone (``keep_out`` in ``bridge/<id>/state``,
docs/keys.md) and the agent goes round it:

* The zone is a disc (centre, radius) plus its **tail**, the ray from the centre toward
  the arm's own table edge (unit vector ``tail``): a hand may pass the base on the table
  side only, never between the base and the edge.  That keeps every path on one side of
  the base, so the arm's pan joint never has to flip across the axis or wind up a turn
  per trial (rest -> disc -> target -> rest circles the base otherwise).
* While the straight line from the hand to its sub-goal is blocked (it cuts the disc or
  crosses the tail), eq 6's goal direction theta_g points at the tangent to the disc on
  the side whose way round does not cross the tail, instead of at the sub-goal.  The
  hand then runs along the tangent, round the disc, and heads for the sub-goal once the
  line is clear.  Eq 7 (the speed) still uses the distance to the sub-goal itself, but
  the speed toward the centre is capped (:func:`approach_cap`) while eq 6 turns.
* While it goes round, a hand heading well off eq 6's goal direction slows
  (:func:`turn_slowing`) until it has turned: at speed, eq 6's turn after a pick is a
  wide arc that swings the hand toward the tail and back.
* The agent goes round the disc grown by a margin (its turning lag), or round the disc
  itself when the sub-goal lies in that margin.  A sub-goal inside the disc is never
  blocked (the task put it there; the arm does its best), and a hand inside the disc
  steers out along the tangent to its edge, the way round.

Eq 6's own obstacle term cannot do this: it repels in proportion to the angle between
the heading and the obstacle, so a hand heading straight at the base is hardly turned
(docs/model.md has the figures).  Pure geometry, no state: the same inputs give the
same steering point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

_hypot, _sqrt, _atan2, _cos, _sin = math.hypot, math.sqrt, math.atan2, math.cos, math.sin
_INSIDE_TURN = 0.5  # rad: a hand inside the disc steers along the edge's tangent at its bearing + this


@dataclass(frozen=True, slots=True)
class KeepOut:
    """A disc the hand must go round plus its tail (table frame, m).

    ``cx, cy``: centre (m); ``radius`` (m); ``ux, uy``: unit vector from the centre toward
    the edge the arm stands at (the tail's direction).
    """

    cx: float
    cy: float
    radius: float
    ux: float
    uy: float

    def __post_init__(self) -> None:
        for name in ("cx", "cy", "radius", "ux", "uy"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"keep_out.{name}: expected a finite number, got {getattr(self, name)!r}")
        if not self.radius > 0.0:
            raise ValueError(f"keep_out.radius: expected > 0 m, got {self.radius}")
        if abs(_hypot(self.ux, self.uy) - 1.0) > 1e-6:
            raise ValueError(f"keep_out.tail: expected a unit vector, got ({self.ux}, {self.uy})")


def _radius(ko: KeepOut, gx: float, gy: float, margin: float) -> float:
    """The disc to go round (m): the zone grown by ``margin``, or the zone itself when the
    sub-goal (gx, gy) lies in the margin (every way to it enters the grown disc)."""
    grown = ko.radius + margin
    return grown if _hypot(gx - ko.cx, gy - ko.cy) > grown else ko.radius


def blocked(ko: KeepOut, x: float, y: float, gx: float, gy: float, margin: float = 0.0) -> bool:
    """Does the straight line from the hand (x, y) to the sub-goal (gx, gy) (m) cut the zone
    (its disc grown by ``margin``, m) or cross its tail?"""
    cx, cy = ko.cx, ko.cy
    r = _radius(ko, gx, gy, margin)
    if _hypot(gx - cx, gy - cy) <= r:
        return False  # a sub-goal inside the disc: go straight for it
    dx, dy = gx - x, gy - y
    ax, ay = cx - x, cy - y
    length2 = dx * dx + dy * dy
    s = (ax * dx + ay * dy) / length2 if length2 > 0.0 else 0.0
    s = 0.0 if s < 0.0 else 1.0 if s > 1.0 else s
    if _hypot(ax - s * dx, ay - s * dy) < r:
        return True
    # The tail: does the segment cross the ray from the centre along (ux, uy)?
    nx, ny = -ko.uy, ko.ux
    a = (x - cx) * nx + (y - cy) * ny  # signed distances of both ends from the ray's line
    b = (gx - cx) * nx + (gy - cy) * ny
    if a * b >= 0.0:
        return False
    s = a / (a - b)
    return (x + s * dx - cx) * ko.ux + (y + s * dy - cy) * ko.uy > 0.0


def approach_cap(ko: KeepOut, x: float, y: float, phi: float, approach_time: float) -> float:
    """Largest speed (m/s) for a hand at (x, y) heading ``phi`` (rad): its speed toward the
    zone's centre at most (distance to the disc's edge) / ``approach_time`` (s); inf when
    heading away.  Eq 6 turns the hand round the zone only so fast; this keeps it out of
    the zone while it turns (a hand heading straight for the base when its sub-goal
    changes would otherwise run well into it)."""
    ox, oy = ko.cx - x, ko.cy - y
    d = _hypot(ox, oy)
    if d <= 1e-9:
        return math.inf
    closing = (ox * _cos(phi) + oy * _sin(phi)) / d  # cosine of the heading off the centre's direction
    if closing <= 0.0:
        return math.inf
    room = d - ko.radius
    return room / (approach_time * closing) if room > 0.0 else 0.0


def turn_slowing(e: float, full_speed_angle: float) -> float:
    """Factor (0..1) on eq 7's target speed for a hand whose heading is ``e`` (rad) off
    eq 6's goal direction: 1 within ``full_speed_angle`` (rad), falling as cos(e) to 0
    at a right angle and beyond.  Eq 6 turns the heading at the same rate whatever the
    speed, so a hand that turns before it speeds up sweeps no wide arc (after a pick, eq
    6's short turn swings a fast hand toward the zone's tail, then back round the zone)."""
    c = _cos(e)
    if c <= 0.0:
        return 0.0
    c0 = _cos(full_speed_angle)
    return 1.0 if c >= c0 else c / c0


def _sense(ko: KeepOut, x: float, y: float, gx: float, gy: float) -> float:
    """+1 to go round the centre counter-clockwise from the hand to the sub-goal, -1 clockwise:
    whichever way does not sweep across the tail."""
    ux, uy = ko.ux, ko.uy

    def angle(px: float, py: float) -> float:  # bearing about the centre, from the tail, in (-pi, pi]
        ox, oy = px - ko.cx, py - ko.cy
        return _atan2(ux * oy - uy * ox, ux * ox + uy * oy)

    a, b = angle(x, y), angle(gx, gy)
    if (a >= 0.0) == (b >= 0.0):
        return 1.0 if b >= a else -1.0  # same side of the tail: straight round
    return 1.0 if a >= 0.0 else -1.0  # opposite sides: round the far side, through +-pi


def steer_point(ko: KeepOut, x: float, y: float, gx: float, gy: float, margin: float = 0.0) -> tuple[float, float]:
    """The point (m) eq 6's goal direction should aim at: the sub-goal, or the way round the
    zone's disc grown by ``margin`` (m).

    Round means the way that does not cross the tail; outside the disc, for the tangent
    point on that side; inside it, along the tangent to the edge ``_INSIDE_TURN`` further round.
    """
    if not blocked(ko, x, y, gx, gy, margin):
        return gx, gy
    cx, cy, r = ko.cx, ko.cy, _radius(ko, gx, gy, margin)
    sense = _sense(ko, x, y, gx, gy)
    ox, oy = x - cx, y - cy
    d = _hypot(ox, oy)
    if d <= r:
        # Along the edge's tangent (from the edge point at the hand's bearing), not along a
        # chord: a chord cuts inside, and a hand held back and re-anchored there every
        # period (docs/model.md) would spiral in toward the base.
        base = _atan2(oy, ox) if d > 1e-9 else _atan2(-ko.uy, -ko.ux)
        turn = base + sense * _INSIDE_TURN
        out = r / _cos(_INSIDE_TURN)
        return cx + out * _cos(turn), cy + out * _sin(turn)
    # Going round counter-clockwise keeps the centre on the hand's left: the tangent
    # direction is the direction to the centre turned clockwise by asin(r / d).
    direction = _atan2(-oy, -ox) - sense * math.asin(r / d)
    reach = _sqrt(d * d - r * r)
    return x + reach * _cos(direction), y + reach * _sin(direction)
