"""Keeping a separation: a cap on eq 7's target speed toward the co-actor's hand.

With a motion bridge in the loop, speed and separation monitoring (docs/safety.md) slows
the real hand once the separation falls within its slowed band above the protective
separation distance S_p, and stops it below S_p.  A hand that only meets that limit from
outside runs on in the model while the real hand is held, is re-anchored, and lunges
again: stops and lag.  Here the agent keeps the margin itself, as the keep-out zone's
approach cap does for the arm's base (keepout.py):

    v cos(a) <= (d_o - d_keep) / tau_m   and   v <= s_keep / tau_m,
    d_keep = S_p + keep  (PAPAc, bridged; S_p from the bridge)
    d_keep = clearance   (the simulated human)

with a the angle between the heading and the co-actor's hand and s_keep the travel left
along the heading before the distance falls to d_keep (no limit when the heading passes
at least d_keep off).  The first bounds the closing speed, which is what S_p grows with
(the bridge charges the approach speed of either hand); the second the distance.  The
hand closes in ever more slowly and comes to rest d_keep away unless eq 6 (avoid.py) has
turned it to pass; there it may still close in at a small ``slide`` speed, so that a
hand whose heading is mostly across slides round instead of stalling.  S_p is the
bridge's own figure (``bridge/<id>/state``), which already includes PAPAc's current
speed: slowing shrinks it, and the cap settles where both agree.  A person does not
know S_p: the simulated human keeps its own clearance, and for a goal inside it (a disc
just passed by the robot's hand, a target next to it) waits, closing in at ``slide``
only, for the robot's hand to make room (PAPAc yields: ``avoid.make_room``).
"""

from __future__ import annotations

import math

_hypot, _cos, _sin, _sqrt = math.hypot, math.cos, math.sin, math.sqrt


def approach_cap(
    x: float, y: float, phi: float, ox: float, oy: float, goal: tuple[float, float] | None, d_keep: float,
    tau_m: float, slide: float = 0.0,
) -> float:  # fmt: skip
    """Largest speed (m/s) for a hand at (x, y) m heading ``phi`` (rad) toward the obstacle
    at (ox, oy) m: its speed toward the obstacle at most (distance - ``d_keep``) / ``tau_m``
    (m, s), and, while the heading would take it nearer than ``d_keep``, the travel left
    before it gets there over ``tau_m``.

    inf when heading away.  A ``goal`` (x, y) m nearer the obstacle than ``d_keep`` (a
    target next to the co-actor's resting hand) lowers ``d_keep`` to the goal's distance:
    the task needs the hand there, and the bridge's own slowed band takes over.  None:
    the hand waits at ``d_keep`` (closing in at ``slide`` only) for the other hand to make
    room.

    At or inside ``d_keep`` the hand may still close in at ``slide`` (m/s): heading
    mostly across (eq 6 turning it round the obstacle) it slides round instead of
    stopping for good with its heading still a little toward the obstacle.
    """
    lx, ly = ox - x, oy - y
    d = _hypot(lx, ly)
    if d <= 1e-9:
        return 0.0
    along = lx * _cos(phi) + ly * _sin(phi)  # m: distance to the point of closest approach
    if along <= 0.0:
        return math.inf
    if goal is not None:
        d_goal = _hypot(goal[0] - ox, goal[1] - oy)
        if d_goal < d_keep:
            d_keep = d_goal
    toward = along / d  # cosine of the heading off the obstacle's direction
    # Closing in: at most (d - d_keep) / tau_m toward it (S_p grows with that speed).
    room = d - d_keep
    cap = room / (tau_m * toward) if room > 0.0 else 0.0
    miss2 = d * d - along * along  # squared distance at closest approach
    k2 = d_keep * d_keep
    if miss2 < k2:  # and no nearer than d_keep: the travel left before the distance falls to it
        travel = along - _sqrt(k2 - miss2)
        reach = travel / tau_m if travel > 0.0 else 0.0
        if reach < cap:
            cap = reach
    creep = slide / toward  # speed whose component toward the obstacle is ``slide``
    return cap if cap > creep else creep
