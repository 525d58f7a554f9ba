"""Avoiding a moving hand: eq 6's obstacle term on where the obstacle is going.

The paper's Discussion: PAPAc's obstacle term "can work for stationary and slow moving
obstacles", but a moving obstacle "would more often than not" run into it.  Eq 6's term

    k_o (phi - theta_o) exp(-c3 |phi - theta_o|) exp(-c4 d_o)

has two gaps for a hand sharing a table with a person's:

1. It sees the obstacle where it is, not where it is going.  Here theta_o and d_o are
   taken to the obstacle's *predicted* position, its position plus its velocity times a
   lead time: the time the hand needs to get there at its current speed, at most
   ``horizon``.  A hand coming at PAPAc is repelled sooner and harder (it is nearer by
   the time they meet); one crossing PAPAc's path is passed behind.
2. It is zero for an obstacle dead ahead (phi = theta_o: the repulsion is proportional to
   the angle) and weak near it, so a hand parked on PAPAc's straight path is hit (the
   goal term pulls the heading back onto the line faster than the repulsion turns it
   away).  Inside a cone of half-width ``cone`` around the obstacle's direction the angle
   in the term is held at ``cone`` on one side, the *pass side*: the side the heading was
   last on outside the cone (so a hand turning away never has the push reversed), or,
   starting inside it, the side the goal lies on, else behind a moving obstacle, else
   the side facing the hand's own resting place (``pass_side`` has the order).  The
   term then never vanishes in front of the obstacle.

3. A goal right next to the obstacle (a target by the co-actor's resting hand, a disc
   the co-actor is about to take) is where the task needs the hand: repelled from the
   obstacle at full strength, the hand circles its goal.  The term fades as the square
   of the goal's distance from the obstacle over the distance kept (``goal_fade``), and
   the approach is left to the speed cap (margin.py) and the bridge's slowed band.

The parameters are their own (``AvoidParams``): eq 6's values are calibrated for the
paper's task without a motion bridge (docs/fidelity.md), where a stiffer repulsion would
move the figures.  Pure functions, no state: the pass side is passed in and returned.
"""

from __future__ import annotations

import math

from papac_net.model.angles import wrap
from papac_net.model.params import AvoidParams

_exp, _hypot, _atan2 = math.exp, math.hypot, math.atan2


def predicted_obstacle(
    x: float, y: float, v: float, ox: float, oy: float, ovx: float, ovy: float, horizon: float
) -> tuple[float, float]:
    """Where the obstacle at (ox, oy) m moving at (ovx, ovy) m/s will be (m) when a hand at
    (x, y) m moving at speed ``v`` (m/s) could get there: lead time d_o / v, at most
    ``horizon`` (s)."""
    d = _hypot(ox - x, oy - y)
    lead = horizon if v * horizon <= d else d / v
    return ox + ovx * lead, oy + ovy * lead


def pass_side(
    side: float, phi: float, theta_o: float, theta_g: float, los_x: float, los_y: float, ovx: float, ovy: float,
    home_x: float, home_y: float, cone: float,
) -> float:  # fmt: skip
    """The side (+1 left, counter-clockwise; -1 right) to pass the obstacle on.

    ``side`` is the previous one (0: none yet), ``phi`` the heading, ``theta_o`` and
    ``theta_g`` the obstacle's and the goal's directions (rad), (los_x, los_y) the line
    of sight from the hand to the obstacle (m), (ovx, ovy) its velocity (m/s),
    (home_x, home_y) the hand's resting place relative to the obstacle (m), ``cone``
    (rad).  Outside the cone: the side the heading is on.  Inside, the previous side;
    when there is none, the goal's side if the goal is at least half a cone off the
    obstacle's direction, else behind a moving obstacle (opposite to its motion across
    the line of sight), else the side facing the hand's own resting place (away from the
    co-actor's arm, which reaches the obstacle from the other side), else left.
    """
    e = wrap(phi - theta_o)
    if abs(e) >= cone:
        return 1.0 if e > 0.0 else -1.0
    if side:
        return side
    g = wrap(theta_g - theta_o)
    if abs(g) >= 0.5 * cone:
        return 1.0 if g > 0.0 else -1.0
    across = los_x * ovy - los_y * ovx  # > 0: the obstacle moves to the left of the line of sight
    if across:
        return -1.0 if across > 0.0 else 1.0
    home = los_x * home_y - los_y * home_x  # > 0: my resting place is left of the line of sight
    if home:
        return 1.0 if home > 0.0 else -1.0
    return 1.0


def obstacle_term(phi: float, theta_o: float, d_o: float, side: float, p: AvoidParams) -> float:
    """Eq 6's repulsion (rad/s^2) from an obstacle in direction ``theta_o`` (rad) at ``d_o``
    (m), with the angle held at ``p.cone`` toward ``side`` inside the cone (never zero
    in front of the obstacle)."""
    e = wrap(phi - theta_o)
    if abs(e) < p.cone:
        e = side * p.cone
    return p.k_o * e * _exp(-p.c3 * abs(e) - p.c4 * d_o)


def goal_fade(d_goal: float, d_keep: float) -> float:
    """Weight (0..1) of the obstacle term for a goal ``d_goal`` (m) from the obstacle:
    (d_goal / d_keep)^2 inside the kept distance ``d_keep`` (m), 1 outside."""
    if d_goal >= d_keep or d_keep <= 0.0:
        return 1.0
    r = d_goal / d_keep
    return r * r


def avoid_term(
    x: float, y: float, phi: float, v: float, theta_g: float,
    ox: float, oy: float, ovx: float, ovy: float, side: float, home_x: float, home_y: float, p: AvoidParams,
) -> tuple[float, float]:  # fmt: skip
    """The moving obstacle's part of eq 6 for a hand at (x, y) m, heading ``phi`` (rad),
    speed ``v`` (m/s), goal direction ``theta_g`` (rad), and the obstacle at (ox, oy) m
    moving at (ovx, ovy) m/s; ``side`` the previous pass side (0: none), (home_x, home_y)
    the hand's resting place (m).  Returns (phi'' term in rad/s^2, the pass side)."""
    px, py = predicted_obstacle(x, y, v, ox, oy, ovx, ovy, p.horizon)
    lx, ly = px - x, py - y
    d = _hypot(lx, ly)
    if d <= 1e-9:
        return 0.0, side
    theta_o = _atan2(ly, lx)
    side = pass_side(side, phi, theta_o, theta_g, lx, ly, ovx, ovy, home_x - px, home_y - py, p.cone)
    return obstacle_term(phi, theta_o, d, side, p), side
