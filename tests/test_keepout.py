"""Keep-out zones (papac_net/model/keepout.py): the geometry, and PAPAc's hand going round an arm's base."""

from __future__ import annotations

import math
import random

import pytest

from papac_net.model import HandAgent, ModelParams, Perception, Seat
from papac_net.model.agent import Disc
from papac_net.model.keepout import KeepOut, blocked, steer_point, turn_slowing

# A zone like side A's arm base's (bridges/motion/drivers/sim_arm.py), its edge at y = 0.
KO = KeepOut(-0.14, 0.26, 0.25, 0.0, -1.0)
# The sim arm's own report: its 0.15 m keep-out cylinder plus 2 cm.
ARM = KeepOut(-0.14, 0.26, 0.17, 0.0, -1.0)


def crosses_tail(ko: KeepOut, a: tuple[float, float], b: tuple[float, float]) -> bool:
    """Does the segment a-b cross the ray from the centre along the tail (independent check)?"""
    # Tail ray here is x = cx, y < cy (ko.tail = (0, -1)).
    (x0, y0), (x1, y1) = a, b
    if (x0 - ko.cx) * (x1 - ko.cx) >= 0.0:
        return False
    s = (ko.cx - x0) / (x1 - x0)
    return y0 + s * (y1 - y0) < ko.cy


def test_blocked_by_the_disc_and_by_the_tail_only():
    assert blocked(KO, 0.3, 0.15, -0.6, 0.42)  # rest -> disc: straight over the base
    assert blocked(KO, 0.3, 0.05, -0.6, 0.1)  # below the base: misses the disc, crosses the tail
    assert not blocked(KO, 0.3, 0.6, -0.6, 0.6)  # well clear, on the table side
    assert not blocked(KO, 0.3, 0.15, 0.6, 0.42)  # rest -> target: same side of the tail
    assert not blocked(KO, 0.3, 0.15, -0.05, 0.3)  # a sub-goal inside the disc is gone for straight
    assert not blocked(KO, 0.1, 0.26, 0.1, 0.26)  # nowhere to go


def test_steer_point_is_the_goal_or_a_tangent_point_on_the_far_side_of_the_tail():
    assert steer_point(KO, 0.3, 0.6, -0.6, 0.6) == (-0.6, 0.6)
    rng = random.Random(1)
    for _ in range(500):
        x, y = rng.uniform(-0.8, 0.8), rng.uniform(0.0, 0.836)
        gx, gy = rng.uniform(-0.8, 0.8), rng.uniform(0.0, 0.836)
        d = math.hypot(x - KO.cx, y - KO.cy)
        if d <= KO.radius or not blocked(KO, x, y, gx, gy):
            continue
        sx, sy = steer_point(KO, x, y, gx, gy)
        assert math.hypot(sx - KO.cx, sy - KO.cy) == pytest.approx(KO.radius, abs=1e-9)
        # A tangent: the radius to the touching point is square to the line of sight.
        assert (sx - x) * (sx - KO.cx) + (sy - y) * (sy - KO.cy) == pytest.approx(0.0, abs=1e-9)
        assert not crosses_tail(KO, (x, y), (sx, sy))


def pursue(ko: KeepOut, start, goal, speed=1.0, dt=0.002, t_max=10.0):
    """A point that moves straight for the steering point (no heading dynamics): path and time."""
    x, y = start
    path, t = [(x, y)], 0.0
    while math.hypot(goal[0] - x, goal[1] - y) > speed * dt and t < t_max:
        sx, sy = steer_point(ko, x, y, *goal)
        d = math.hypot(sx - x, sy - y)
        x, y = x + (sx - x) / d * speed * dt, y + (sy - y) / d * speed * dt
        path.append((x, y))
        t += dt
    return path, t


def test_following_the_steering_point_goes_round_the_table_side_and_arrives():
    rng = random.Random(2)
    for _ in range(200):
        start = (rng.uniform(0.1, 0.5), rng.uniform(0.05, 0.25))  # resting region
        goal = (-0.6, rng.uniform(0.28, 0.56))  # disc positions
        for a, b in ((start, goal), (goal, start)):
            path, t = pursue(KO, a, b)
            assert t < 10.0, (a, b)
            assert not any(crosses_tail(KO, p, q) for p, q in zip(path, path[1:])), (a, b)
            # Outside the disc it runs on tangents and arcs: never more than a step inside.
            assert min(math.hypot(x - KO.cx, y - KO.cy) for x, y in path) > KO.radius - 0.01


def test_a_hand_inside_the_disc_gets_out_on_the_way_round():
    for start in ((-0.14, 0.30), (-0.05, 0.27), (-0.2, 0.2), (-0.14, 0.26)):
        path, t = pursue(KO, start, (-0.6, 0.42))
        assert t < 3.0
        assert not any(crosses_tail(KO, p, q) for p, q in zip(path, path[1:]))
        out = next(i for i, (x, y) in enumerate(path) if math.hypot(x - KO.cx, y - KO.cy) > KO.radius)
        # Once out it stays out (give a step for the inside rule's tangent to meet the edge).
        assert all(math.hypot(x - KO.cx, y - KO.cy) > KO.radius - 0.01 for x, y in path[out:])


@pytest.mark.parametrize(
    "bad",
    [
        dict(radius=0.0),
        dict(radius=-1.0),
        dict(ux=0.0, uy=0.0),
        dict(ux=0.5, uy=0.5),
        dict(cx=math.nan),
        dict(uy=math.inf),
    ],
)
def test_an_impossible_zone_is_refused(bad):
    args = dict(cx=-0.14, cy=0.26, radius=0.25, ux=0.0, uy=-1.0) | bad
    with pytest.raises(ValueError, match="keep_out"):
        KeepOut(**args)


def run_to_disc(
    keep_out: KeepOut | None,
    rest: tuple[float, float],
    disc: tuple[float, float],
    seed: int,
    heading: float = math.pi / 2,
):
    """PAPAc's hand alone at the table (eq 6-10, its own parameters), from rest until it
    reaches the disc; ``heading`` (rad) at the start, as the last movement left it."""
    agent = HandAgent(ModelParams().agent, dt=0.001, seed=seed)
    agent.seat(Seat("A", rest, (0.0, 0.0)), place_at_rest=True)
    agent.new_trial()
    agent.phi = heading
    per = Perception(
        disc=Disc.FREE,
        disc_x=disc[0],
        disc_y=disc[1],
        target_x=0.6,
        target_y=0.418,
        coactor_present=False,
        keep_out=keep_out,
    )
    path = [(agent.x, agent.y)]
    for _ in range(5000):
        agent.step(per)
        path.append((agent.x, agent.y))
        if math.hypot(agent.x - disc[0], agent.y - disc[1]) < 0.02:
            return path, agent.t
    return path, math.inf


def test_papac_goes_round_the_base_with_eq6_and_loses_little_time():
    rng = random.Random(3)
    times, times_straight, closest = [], [], []
    crossings_straight = 0
    for seed in range(40):
        rest, disc = (rng.uniform(0.1, 0.5), rng.uniform(0.05, 0.25)), (-0.6, rng.uniform(0.28, 0.56))
        heading = rng.uniform(-math.pi, math.pi)
        path, t = run_to_disc(ARM, rest, disc, seed, heading)
        straight, t0 = run_to_disc(None, rest, disc, seed, heading)
        assert t < math.inf and t0 < math.inf
        assert not any(crosses_tail(ARM, p, q) for p, q in zip(path, path[1:])), (rest, disc)
        crossings_straight += any(crosses_tail(ARM, p, q) for p, q in zip(straight, straight[1:]))
        closest.append(min(math.hypot(x - ARM.cx, y - ARM.cy) for x, y in path))
        times.append(t)
        times_straight.append(t0)
    # Without the zone, many of these paths pass between the base and the edge.
    assert crossings_straight >= 5
    # Round at 0.17 + 0.08 m; the heading's lag cuts inside that, and the approach cap keeps
    # the hand out of the arm's own 0.15 m keep-out cylinder.
    assert min(closest) > 0.15, min(closest)
    assert sum(times) / len(times) < 1.25 * sum(times_straight) / len(times_straight)


def test_turn_slowing_is_full_speed_near_the_goal_direction_and_none_across_it():
    a = 1.05
    assert [turn_slowing(e, a) for e in (0.0, 0.5, -1.0, a)] == [1.0, 1.0, 1.0, 1.0]
    assert turn_slowing(1.3, a) == pytest.approx(math.cos(1.3) / math.cos(a))
    assert turn_slowing(-1.3, a) == turn_slowing(1.3, a)
    falling = [turn_slowing(a + k * (math.pi / 2 - a) / 10, a) for k in range(11)]
    assert all(x > y for x, y in zip(falling, falling[1:])) and falling[-1] < 1e-12
    assert turn_slowing(2.0, a) == turn_slowing(math.pi, a) == turn_slowing(-3.0, a) == 0.0


def test_no_zone_means_the_same_steps():
    a, _ = run_to_disc(None, (0.3, 0.15), (-0.6, 0.4), 5)
    b, _ = run_to_disc(KeepOut(5.0, 5.0, 0.1, 0.0, -1.0), (0.3, 0.15), (-0.6, 0.4), 5)  # far away
    assert a == b


def test_the_agent_node_reads_the_zone_from_the_bridge_state_and_refuses_a_bad_one():
    from papac_net.nodes.agent_node import keep_out_from_wire
    from papac_net.wire.codec import decode, encode

    sent = {
        "mode": "tracking",
        "separation_m": 1.0,
        "s_p_m": 0.2,
        "v_scale": 1.0,
        "counters": {},
        "keep_out": {"centre": [-0.14, 0.26], "radius": 0.17, "tail": [0.0, -1.0]},
    }
    msg = decode("bridge_state", encode("bridge_state", seq=0, **sent))
    assert keep_out_from_wire(msg.keep_out) == KeepOut(-0.14, 0.26, 0.17, 0.0, -1.0)
    del sent["keep_out"]
    assert keep_out_from_wire(decode("bridge_state", encode("bridge_state", seq=0, **sent)).keep_out) is None
    sent["keep_out"] = {"centre": [0.0, 0.0], "radius": 0.2, "tail": [0.0, 0.0]}
    with pytest.raises(ValueError, match="unit vector"):
        keep_out_from_wire(decode("bridge_state", encode("bridge_state", seq=0, **sent)).keep_out)


def test_a_sub_goal_in_the_margin_is_reached_round_the_zone_itself():
    """A resting spot 0.24 m from the base axis lies inside the zone grown by PAPAc's 0.08 m
    margin: every line to it enters the grown disc, so the way round is the zone's own
    edge (and a cap on the approach that never lets the hand reach it would deadlock)."""
    margin = ModelParams().agent.keep_out.margin
    goal = (0.1, 0.25)
    assert ARM.radius < math.hypot(goal[0] - ARM.cx, goal[1] - ARM.cy) < ARM.radius + margin
    for start in ((-0.6, 0.3), (-0.6, 0.45), (-0.4, 0.1), (-0.3, 0.55)):
        assert blocked(ARM, *start, *goal, margin)
        sx, sy = steer_point(ARM, *start, *goal, margin)
        assert math.hypot(sx - ARM.cx, sy - ARM.cy) == pytest.approx(ARM.radius, abs=1e-9)
        # And PAPAc's own dynamics get there, round the table side, outside the cylinder.
        agent = HandAgent(ModelParams().agent, dt=0.001, seed=1)
        agent.seat(Seat("A", goal, (0.0, 0.0)), place_at_rest=False)
        agent.new_trial()
        agent.x, agent.y, agent.phi = start[0], start[1], 0.0
        per = Perception(disc=Disc.ABSENT, coactor_present=False, keep_out=ARM)
        path = [(agent.x, agent.y)]
        for _ in range(4000):
            agent.step(per)
            path.append((agent.x, agent.y))
        assert math.hypot(agent.x - goal[0], agent.y - goal[1]) < 0.01, (start, agent.x, agent.y)
        assert not any(crosses_tail(ARM, p, q) for p, q in zip(path, path[1:])), start
        assert min(math.hypot(x - ARM.cx, y - ARM.cy) for x, y in path) > 0.15
