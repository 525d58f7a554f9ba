"""Avoiding the co-actor's moving hand (avoid.py) and keeping a separation (margin.py)."""

import dataclasses
import math

import pytest

from papac_net.model import Disc, HandAgent, ModelParams, Perception, Seat
from papac_net.model.avoid import avoid_term, obstacle_term, pass_side, predicted_obstacle
from papac_net.model.heading import obstacle_term as eq6_obstacle_term
from papac_net.model.margin import approach_cap

P = ModelParams()
AV = P.agent.avoid
START = (0.3, 0.15)


def _carry(goal, obstacle, avoid, s_p=0.16, obstacle_v=(0.0, 0.0), seconds=4.0, params=P.agent):
    """PAPAc carrying a disc handed to it from START to ``goal``, the co-actor's hand at
    ``obstacle`` (moving at ``obstacle_v``).  Returns (closest approach m, time to the goal s
    or None, lowest y reached m)."""
    a = HandAgent(params, dt=P.dt)
    a.seat(Seat("A", START, (0.4, 0.2)), place_at_rest=True)
    gx, gy = goal
    a.phi = math.atan2(gy - a.y, gx - a.x)  # heading straight for the goal, through the obstacle
    per = Perception(
        disc=Disc.MINE, passed_to_me=True, target_x=gx, target_y=gy, coactor_present=True, coactor_known=True
    )
    per.avoid, per.s_p = avoid, s_p
    per.co_vx, per.co_vy = obstacle_v
    closest, low = math.inf, math.inf
    for i in range(int(seconds / P.dt)):
        t = i * P.dt
        per.co_x, per.co_y = obstacle[0] + obstacle_v[0] * t, obstacle[1] + obstacle_v[1] * t
        a.step(per)
        closest = min(closest, math.hypot(a.x - per.co_x, a.y - per.co_y))
        low = min(low, a.y)
        if math.hypot(a.x - gx, a.y - gy) < 0.01:
            return closest, t, low
    return closest, None, low


GOALS = [(-0.6, 0.5), (0.6, 0.75), (-0.6, 0.15), (-0.3, 0.6)]


@pytest.mark.parametrize("goal", GOALS)
def test_a_hand_parked_on_the_straight_path_is_hit_by_eq_6_and_passed_at_a_margin_with_avoidance(goal):
    mid = ((START[0] + goal[0]) / 2, (START[1] + goal[1]) / 2)
    hit, t_hit, _ = _carry(goal, mid, avoid=False)
    assert hit < 0.01  # eq 6 as printed: dead ahead, no turn (the symmetric term is zero)
    assert t_hit is not None
    closest, t, _ = _carry(goal, mid, avoid=True)
    # The kept distance is S_p (0.16 m here) + keep; the heading term turns the hand first.
    assert closest >= 0.16 + AV.keep - 0.01, closest
    assert t is not None and t < t_hit + 1.0, (t, t_hit)


def test_without_the_symmetry_break_the_dead_ahead_hand_is_run_into():
    # Same stiffness, no cone: eq 6's form alone gives no turn dead ahead, and the hand
    # creeps (at the cap's slide speed) straight into it.
    params = dataclasses.replace(P.agent, avoid=dataclasses.replace(AV, cone=0.0))
    closest, _, _ = _carry((-0.6, 0.15), (-0.15, 0.15), avoid=True, params=params, seconds=6.0)
    assert closest < 0.01
    closest, t, _ = _carry((-0.6, 0.15), (-0.15, 0.15), avoid=True, seconds=6.0)
    assert closest > 0.19 and t is not None


def test_a_hand_coming_head_on_is_avoided_sooner_with_its_velocity():
    # The co-actor's hand comes straight at PAPAc along PAPAc's path at 0.8 m/s.
    goal = (-0.6, 0.15)
    far = (-0.6, 0.15)
    no_lead = dataclasses.replace(P.agent, avoid=dataclasses.replace(AV, horizon=0.0))
    with_lead, _, _ = _carry(goal, far, avoid=True, obstacle_v=(0.8, 0.0), seconds=1.2)
    without, _, _ = _carry(goal, far, avoid=True, obstacle_v=(0.8, 0.0), seconds=1.2, params=no_lead)
    eq6, _, _ = _carry(goal, far, avoid=False, obstacle_v=(0.8, 0.0), seconds=1.2)
    assert eq6 < 0.02
    assert with_lead > without + 0.02 and with_lead > 0.1, (with_lead, without)


def test_the_term_never_vanishes_in_front_of_the_obstacle_and_keeps_its_side():
    assert eq6_obstacle_term(0.3, 0.3, 0.2, P.agent.heading) == 0.0  # the paper's gap
    left = obstacle_term(0.3, 0.3, 0.2, 1.0, AV)
    right = obstacle_term(0.3, 0.3, 0.2, -1.0, AV)
    assert left > 0.0 and right == -left
    # Inside the cone the push keeps to the pass side even across the obstacle's bearing.
    assert obstacle_term(0.3 - 0.5 * AV.cone, 0.3, 0.2, 1.0, AV) == left
    # Outside the cone it is eq 6's own form with the avoidance constants.
    e = 2 * AV.cone
    assert obstacle_term(e, 0.0, 0.2, -1.0, AV) == pytest.approx(AV.k_o * e * math.exp(-AV.c3 * e - AV.c4 * 0.2))


def test_pass_side_rules():
    c = AV.cone
    args = dict(los_x=1.0, los_y=0.0, ovx=0.0, ovy=0.0, home_x=0.0, home_y=0.0, cone=c)
    assert pass_side(0.0, 2 * c, 0.0, 0.0, **args) == 1.0  # outside the cone: the heading's side
    assert pass_side(1.0, -2 * c, 0.0, 0.0, **args) == -1.0
    assert pass_side(-1.0, 0.0, 0.0, 0.0, **args) == -1.0  # inside: kept
    assert pass_side(0.0, 0.0, 0.0, 0.5, **args) == 1.0  # none yet: the goal's side
    moving_left = {**args, "ovy": 1.0}
    assert pass_side(0.0, 0.0, 0.0, 0.0, **moving_left) == -1.0  # behind a hand moving left
    home_left = {**args, "home_y": 0.3}
    assert pass_side(0.0, 0.0, 0.0, 0.0, **home_left) == 1.0  # toward my own resting place
    assert pass_side(0.0, 0.0, 0.0, 0.0, **args) == 1.0  # nothing to go by: left


def test_predicted_obstacle_leads_by_the_time_to_get_there():
    # 0.5 m away at 1 m/s: 0.5 s, capped at the horizon.
    assert predicted_obstacle(0.0, 0.0, 1.0, 0.5, 0.0, 0.0, 1.0, 10.0) == pytest.approx((0.5, 0.5))
    assert predicted_obstacle(0.0, 0.0, 1.0, 0.5, 0.0, 0.0, 1.0, 0.2) == pytest.approx((0.5, 0.2))
    assert predicted_obstacle(0.0, 0.0, 0.0, 0.5, 0.0, 0.0, 1.0, 0.2) == pytest.approx((0.5, 0.2))
    term, side = avoid_term(0.0, 0.0, 0.0, 1.0, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0, AV)
    assert side == -1.0 and term < 0.0  # home to the right: pass right


def test_approach_cap():
    # Heading straight at a hand 0.5 m away, keep 0.2 m: 0.3 m of travel left.
    assert approach_cap(0.0, 0.0, 0.0, 0.5, 0.0, (9.0, 9.0), 0.2, 0.25) == pytest.approx(0.3 / 0.25)
    assert approach_cap(0.0, 0.0, 0.0, 0.2, 0.0, (9.0, 9.0), 0.2, 0.25) == 0.0
    assert approach_cap(0.0, 0.0, math.pi, 0.5, 0.0, (9.0, 9.0), 0.2, 0.25) == math.inf  # heading away
    # A heading that passes 0.25 m off: only its closing speed is bounded.
    d = math.hypot(0.5, 0.25)
    assert approach_cap(0.0, 0.0, 0.0, 0.5, 0.25, (9.0, 9.0), 0.2, 0.25) == pytest.approx((d - 0.2) / 0.25 / (0.5 / d))
    # At the kept distance, heading mostly across: it may close in at the slide speed.
    assert approach_cap(0.0, 0.0, 1.2, 0.2, 0.0, (9.0, 9.0), 0.2, 0.25, 0.05) == pytest.approx(0.05 / math.cos(1.2))
    # A goal next to the hand (a target by the co-actor's resting hand): the hand may go as
    # near as its goal is.
    assert approach_cap(0.0, 0.0, 0.0, 0.5, 0.0, (0.4, 0.0), 0.2, 0.25) == pytest.approx(0.4 / 0.25)
    # Without a goal to go by (the simulated human) it waits at the kept distance.
    assert approach_cap(0.0, 0.0, 0.0, 0.5, 0.0, None, 0.2, 0.25) == pytest.approx(0.3 / 0.25)


def test_avoidance_off_is_eq_6_step_for_step():
    # The avoidance fields left at their defaults change nothing (papac sim, the avatar-free
    # demo): two runs, one with a Perception that only spells the defaults out.
    goal, mid = (-0.6, 0.5), (-0.15, 0.325)
    base = _carry(goal, mid, avoid=False, s_p=math.nan)
    again = _carry(goal, mid, avoid=False, s_p=0.3)
    assert base == again


def _crossing_y(goal, obstacle, params, s_p=0.16, seconds=4.0):
    """y (m) of the hand carried from START to ``goal`` where it crosses the x of a still
    co-actor hand at ``obstacle``; closest approach (m); time to the goal (s or None)."""
    a = HandAgent(params, dt=P.dt)
    a.seat(Seat("A", START, (0.4, 0.2)), place_at_rest=True)
    a.phi = math.atan2(goal[1] - a.y, goal[0] - a.x)
    per = Perception(
        disc=Disc.MINE, passed_to_me=True, target_x=goal[0], target_y=goal[1], coactor_present=True, coactor_known=True
    )
    per.avoid, per.s_p = True, s_p
    per.co_x, per.co_y = obstacle
    closest, crossed = math.inf, None
    for i in range(int(seconds / P.dt)):
        x0 = a.x
        a.step(per)
        closest = min(closest, math.hypot(a.x - per.co_x, a.y - per.co_y))
        if crossed is None and (x0 - obstacle[0]) * (a.x - obstacle[0]) <= 0.0:
            crossed = a.y
        if math.hypot(a.x - goal[0], a.y - goal[1]) < 0.01:
            return crossed, closest, i * P.dt
    return crossed, closest, None


def test_a_hand_goes_round_the_coactors_hand_on_the_side_away_from_its_arm():
    # The co-actor sits on side B: its arm reaches its hand from +y.  The hand sits
    # 0.1 m below PAPAc's straight path (outside the cone), so eq 6 alone passes above
    # it, between the co-actor's hand and the co-actor (through its forearm).
    goal, obstacle = (-0.6, 0.5), (-0.15, 0.21)
    assert not AV.go_round and P.human.avoid.go_round  # the simulated person's behaviour; PAPAc's is off
    y_off, _, _ = _crossing_y(goal, obstacle, P.agent)
    assert y_off is not None and y_off > obstacle[1]  # the wrong side: the control
    on = dataclasses.replace(P.agent, avoid=dataclasses.replace(AV, go_round=True))
    y_on, closest, t = _crossing_y(goal, obstacle, on)
    assert y_on is not None and y_on < obstacle[1], y_on
    assert closest >= 0.16 + AV.keep - 0.01, closest
    assert t is not None and t < 2.5, t


def _rest_for(seconds, disc, co, rest=(0.45, 0.15), target=(0.6, 0.25), params=P.agent):
    """Where PAPAc's resting hand (side A) settles, bridged, with the co-actor's hand at ``co``."""
    a = HandAgent(params, dt=P.dt)
    a.seat(Seat("A", (0.3, 0.15), (0.4, 0.2)), place_at_rest=True)
    a.rest_x, a.rest_y = rest
    per = Perception(disc=disc, target_x=target[0], target_y=target[1], coactor_present=True, coactor_known=True)
    per.avoid, per.s_p = True, 0.16
    per.co_x, per.co_y = co
    for _ in range(int(seconds / P.dt)):
        a.step(per)
    return a.x, a.y


def test_a_resting_hand_clears_the_target_the_coactor_carries_the_disc_to():
    target = (0.6, 0.25)
    far = (-0.5, 0.7)
    x, y = _rest_for(3.0, Disc.THEIRS, far)
    assert math.hypot(x - target[0], y - target[1]) >= AV.goal_room - 0.02, (x, y)
    assert y >= 0.05 - 0.01  # not past the resting region's edge-side bound
    # Control: nobody carries the disc (between trials), so the hand rests where it was drawn.
    x, y = _rest_for(3.0, Disc.ABSENT, far)
    assert math.hypot(x - 0.45, y - 0.15) < 0.02, (x, y)


def test_a_resting_hand_pushed_toward_its_edge_slides_along_it():
    co = (0.3, 0.3)  # straight above the rest spot: a radial push would leave the table's side
    x, y = _rest_for(3.0, Disc.ABSENT, co, rest=(0.3, 0.15))
    assert y >= 0.05 - 0.01, y
    assert math.hypot(x - co[0], y - co[1]) >= AV.make_room - 0.02, (x, y)


def test_going_round_with_nothing_kept_heads_for_the_goal():
    # keep = 0 and a solo bridge's S_p of 0: no zone to go round (and no zero-radius one).
    on = dataclasses.replace(P.agent, avoid=dataclasses.replace(AV, go_round=True, keep=0.0))
    y, closest, t = _crossing_y((-0.6, 0.5), (-0.15, 0.21), on, s_p=0.0)
    assert t is not None


def test_a_resting_hand_clears_the_disc_it_passed_for_the_coactor_to_take():
    # Just released a pass by the co-actor's side: the co-actor (a person keeping its own
    # clearance from a robot's hand) needs the disc clear of my hand before it takes it.
    a = HandAgent(P.agent, dt=P.dt)
    a.seat(Seat("A", (0.3, 0.15), (0.4, 0.2)), place_at_rest=True)
    a.rest_x, a.rest_y = 0.3, 0.2
    disc, co = (0.33, 0.3), (0.4, 0.6)
    per = Perception(disc=Disc.FREE, disc_x=disc[0], disc_y=disc[1], passed_by_me=True, coactor_present=True)
    per.coactor_known, per.avoid, per.s_p = True, True, 0.16
    per.co_x, per.co_y = co
    for _ in range(int(2.0 / P.dt)):
        a.step(per)
    assert math.hypot(a.x - disc[0], a.y - disc[1]) >= AV.goal_room - 0.02, (a.x, a.y)
    assert a.y >= 0.05 - 0.01  # along the resting region's edge, not off it
    # A disc free but not mine to leave (nobody passed it): no such room is kept.
    per.passed_by_me = False
    b = HandAgent(dataclasses.replace(P.agent, decision=dataclasses.replace(P.agent.decision, sigma_s=-5.0)), dt=P.dt)
    b.seat(Seat("A", (0.3, 0.15), (0.4, 0.2)), place_at_rest=True)
    b.rest_x, b.rest_y = 0.3, 0.2
    for _ in range(int(2.0 / P.dt)):
        b.step(per)
    assert math.hypot(b.x - 0.3, b.y - 0.2) < 0.02, (b.x, b.y)


def _person_passing(co, co_keep_out=None, seconds=4.0):
    """The simulated person (side B, bridged, no S_p) carrying the disc to its pass location
    (0.3, 0.15) on PAPAc's side, PAPAc's resting hand at ``co``.  Returns the hand's position
    when it released the pass (None: not released in ``seconds``)."""
    a = HandAgent(P.human, dt=P.dt)
    a.seat(Seat("B", (0.3, 0.686), (0.4, 0.2)), place_at_rest=True)
    a.x, a.y = -0.3, 0.45
    a.pass_x, a.pass_y = 0.3, 0.15
    a.x_p = 1.0  # in the pass mode; the target by PAPAc's edge keeps it there (eq 10)
    per = Perception(disc=Disc.MINE, target_x=0.6, target_y=0.0836, coactor_present=True, coactor_known=True)
    per.avoid, per.co_keep_out = True, co_keep_out
    per.co_x, per.co_y = co
    for _ in range(int(seconds / P.dt)):
        a.step(per)
        if a.releasing:
            return a.x, a.y
    return None


def test_a_person_kept_off_its_pass_location_by_the_robots_hand_puts_the_disc_down_by_it():
    pass_at = (0.3, 0.15)
    # Nobody there: released at the pass location.
    free = _person_passing(co=(0.3, 0.7))
    assert free is not None and math.hypot(free[0] - pass_at[0], free[1] - pass_at[1]) <= 0.06, free
    # PAPAc's resting hand on it: the person stops at its clearance and puts the disc down
    # there, short of the pass location, instead of waiting for the hand to make room.
    co = (0.32, 0.12)
    held = _person_passing(co=co)
    assert held is not None, "the person waited at the robot's hand with the disc"
    d_pass = math.hypot(held[0] - pass_at[0], held[1] - pass_at[1])
    assert 0.06 < d_pass <= P.human.passing.held_release_distance + 1e-9, held
    assert math.hypot(held[0] - co[0], held[1] - co[1]) >= P.human.avoid.clearance - 0.03, held


def test_a_person_puts_no_pass_down_against_the_robots_base():
    # The robot's base zone covers where the person would stop: no release there (the
    # arm cannot put its tool down by its own base); the person keeps waiting instead.
    from papac_net.model.keepout import KeepOut

    co = (0.32, 0.12)
    held = _person_passing(co=co)
    assert held is not None
    base = KeepOut(held[0], held[1], 0.1, 0.0, -1.0)
    assert _person_passing(co=co, co_keep_out=base, seconds=2.0) is None
    # Waiting on, it puts the disc down once its hand is clear of the zone and its margin.
    later = _person_passing(co=co, co_keep_out=base, seconds=4.0)
    assert later is not None, "the person never put the disc down"
    assert math.hypot(later[0] - base.cx, later[1] - base.cy) > base.radius + P.human.keep_out.margin, later


def _person_resting(off_way, seconds=3.0):
    """The simulated person resting on side B while PAPAc's hand at (-0.3, 0.5) carries the
    disc to target 3 (0.6, 0.5852); returns where the person's resting hand settles."""
    return _resting(P.human, "B", (0.3, 0.65), (-0.3, 0.5), (0.6, 0.5852), off_way, seconds)


def _resting(hand, side, rest, co, target, off_way, seconds=3.0):
    """Where a hand with parameters ``hand``, seated on ``side`` and resting at ``rest``,
    settles while the co-actor's hand at ``co`` carries the disc to ``target``."""
    av = dataclasses.replace(hand.avoid, off_way=off_way)
    a = HandAgent(dataclasses.replace(hand, avoid=av), dt=P.dt)
    centre = (0.3, 0.686) if side == "B" else (0.3, 0.15)
    a.seat(Seat(side, centre, (0.4, 0.2)), place_at_rest=True)
    a.rest_x, a.rest_y = rest
    per = Perception(disc=Disc.THEIRS, target_x=target[0], target_y=target[1], coactor_present=True)
    per.coactor_known, per.avoid, per.co_x, per.co_y = True, True, co[0], co[1]
    for _ in range(int(seconds / P.dt)):
        a.step(per)
    return a.x, a.y


def _off_segment(p, a, b):
    (ax, ay), (bx, by) = a, b
    sx, sy = bx - ax, by - ay
    u = max(0.0, min(1.0, ((p[0] - ax) * sx + (p[1] - ay) * sy) / (sx * sx + sy * sy)))
    return math.hypot(p[0] - ax - u * sx, p[1] - ay - u * sy)


def test_a_person_moves_its_resting_hand_out_of_the_robots_way_to_the_target():
    # The way runs along the person's resting region (y 0.586-0.786): the farthest off it
    # the region allows is its edge, square to the way from where the hand rested.
    way = ((-0.3, 0.5), (0.6, 0.5852))
    x, y = _person_resting(off_way=True)
    assert abs(y - 0.786) < 0.01 and abs(x - 0.3) < 0.05, (x, y)
    assert math.hypot(x - 0.6, y - 0.5852) >= P.human.avoid.goal_room - 0.02, (x, y)
    off = _off_segment((x, y), *way)
    # Off only the target (PAPAc's own rule): the hand stays nearer the way.
    x, y = _person_resting(off_way=False)
    assert math.hypot(x - 0.6, y - 0.5852) >= P.human.avoid.goal_room - 0.02, (x, y)
    assert _off_segment((x, y), *way) < off - 0.05, (x, y, off)


def test_papac_moves_its_resting_hand_out_of_the_persons_way_to_the_target():
    # The person carries the disc to target 1 (0.6, 0.2508), by PAPAc's resting region on
    # side A (y 0.05-0.25): PAPAc's resting hand goes to the region's edge, off the way.
    assert P.agent.avoid.off_way
    co, target = (-0.3, 0.35), (0.6, 0.2508)
    x, y = _resting(P.agent, "A", (0.3, 0.17), co, target, off_way=True)
    assert abs(y - 0.05) < 0.01, (x, y)
    assert math.hypot(x - target[0], y - target[1]) >= P.agent.avoid.goal_room - 0.02, (x, y)
    off = _off_segment((x, y), co, target)
    x, y = _resting(P.agent, "A", (0.3, 0.17), co, target, off_way=False)
    assert _off_segment((x, y), co, target) < off - 0.05, (x, y, off)
