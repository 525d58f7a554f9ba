"""The leash (papac_net/model/leash.py): a bridged model hand stays near a slower real hand."""

from __future__ import annotations

import dataclasses
import math

from papac_net.model import Disc, HandAgent, ModelParams, Perception, Seat
from papac_net.model.leash import leash_cap
from papac_net.model.params import FollowParams

P = ModelParams()
FOLLOW = P.agent.follow
REANCHOR_LAG_M = 0.15  # the node re-anchors a model this far ahead (agent_node)


def test_the_cap_is_the_real_speed_at_the_leash_and_more_inside_it():
    assert math.isclose(leash_cap(0.0, 0.3, 0.08, 0.1), 0.3 + 0.8)
    assert math.isclose(leash_cap(0.04, 0.3, 0.08, 0.1), 0.3 + 0.4)
    assert leash_cap(0.08, 0.3, 0.08, 0.1) == 0.3
    assert leash_cap(0.5, 0.3, 0.08, 0.1) == 0.3  # never below the real hand's speed


def _reach(follow: FollowParams | None, v_max: float = 0.6, a_max: float = 2.0, seconds: float = 4.0):
    """PAPAc reaching for a disc 0.85 m away while a slower hand follows its setpoints, as
    the agent node runs it: re-anchored (position toward the real hand at 1.2 m/s at most,
    speed reset to the real hand's) while more than 15 cm behind.  The real hand is a point
    that takes the model's velocity plus 10 /s of the lag as its own, within ``v_max`` m/s
    and ``a_max`` m/s^2: a stand-in for an arm, whose own limits are not under test here.
    Returns (largest lag m, re-anchored steps, time the real hand reached the disc s or None)."""
    params = P.agent if follow is None else dataclasses.replace(P.agent, follow=follow)
    a = HandAgent(params, dt=P.dt)
    a.seat(Seat("A", (0.3, 0.15), (0.4, 0.2)), place_at_rest=True)
    per = Perception(disc=Disc.FREE, disc_x=-0.5, disc_y=0.4)
    rx, ry, vx, vy = a.x, a.y, 0.0, 0.0
    worst, held, dt = 0.0, 0, P.dt
    for i in range(int(seconds / dt)):
        lag = math.hypot(a.x - rx, a.y - ry)
        speed = math.hypot(vx, vy)
        if lag > REANCHOR_LAG_M:
            held += 1
            f = min(1.0, 1.2 * dt / lag)
            a.reanchor(a.x + f * (rx - a.x), a.y + f * (ry - a.y), speed=speed)
        if follow is not None and follow.leash:
            per.speed_cap = leash_cap(lag, speed, follow.leash, follow.leash_time)
        a.step(per)
        mvx, mvy = a.velocity[0], a.velocity[1]
        wx, wy = mvx + (a.x - rx) / 0.1, mvy + (a.y - ry) / 0.1
        w = math.hypot(wx, wy)
        if w > v_max:
            wx, wy = wx * v_max / w, wy * v_max / w
        ex, ey = wx - vx, wy - vy
        e = math.hypot(ex, ey)
        k = min(1.0, a_max * dt / e) if e > 0.0 else 0.0
        vx, vy = vx + k * ex, vy + k * ey
        rx, ry = rx + vx * dt, ry + vy * dt
        worst = max(worst, lag)
        if math.hypot(rx + 0.5, ry - 0.4) < 0.02:
            return worst, held, i * dt
    return worst, held, None


def test_on_the_leash_the_model_stays_near_a_slower_hand_and_is_never_re_anchored():
    free_lag, free_held, free_t = _reach(None)
    lag, held, t = _reach(FOLLOW)
    # Control: off the leash the model runs away from the slower hand, to where the node
    # re-anchors it and resets its speed: the saw-tooth.
    assert free_lag > REANCHOR_LAG_M and free_held > 0, (free_lag, free_held)
    assert lag < FOLLOW.leash + 0.03 and held == 0, (lag, held)
    # This stand-in loses nothing to the saw-tooth (it speeds up as the model lunges); the
    # leash costs it under 10 %.  With the simulated arms it saves time: docs/fidelity.md.
    assert t is not None and free_t is not None and t <= 1.1 * free_t, (t, free_t)


def _peak_speed(cap: float | None, seconds: float = 2.0) -> float:
    """PAPAc's fastest speed (m/s) reaching for a disc 0.85 m away, its speed cap held at ``cap``."""
    a = HandAgent(P.agent, dt=P.dt)
    a.seat(Seat("A", (0.3, 0.15), (0.4, 0.2)), place_at_rest=True)
    per = Perception(disc=Disc.FREE, disc_x=-0.5, disc_y=0.4)
    if cap is not None:
        per.speed_cap = cap
    peak = 0.0
    for _ in range(int(seconds / P.dt)):
        a.step(per)
        peak = max(peak, math.hypot(a.velocity[0], a.velocity[1]))
    return peak


def test_the_model_keeps_under_its_speed_cap_and_has_none_by_default():
    assert Perception().speed_cap == math.inf
    free = _peak_speed(None)
    assert free > 1.0, free  # the control: uncapped, the reach is fast
    assert _peak_speed(math.inf) == free
    capped = _peak_speed(0.3)
    assert 0.29 < capped <= 0.3 + 1e-9, capped  # eq 7's speed loop is critically damped: no overshoot
