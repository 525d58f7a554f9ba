"""The hand agent in closed loop with the task: passing, working alone, slowing, liveness."""

import dataclasses
import math

from papac_net.model import Disc, Goal, HandAgent, ModelParams, Perception, Seat
from papac_net.sim import fill_perception, hand_of, seat_for
from papac_net.task import Layout, Protocol, Task

P = ModelParams()


def _agent(params=P.agent, seed=0):
    a = HandAgent(params, dt=P.dt, seed=seed, record_submovements=True)
    return a


DEFAULT_LAYOUT = Layout()


def _solo_or_paired(present: bool, trials=10, targets=None, seed=0, layout=DEFAULT_LAYOUT):
    """PAPAc at the table; the co-actor's hand is parked at its rest and never moves."""
    task = Task(
        layout, Protocol(blocks=1, inter_trial_s=0.2, block_pause_s=0.0), ("papac", "other"), trials=trials, seed=seed
    )
    if targets is not None:
        task.schedule = [(0, targets) for _ in range(trials)]
    agent, other = _agent(seed=seed), _agent(seed=seed + 1)
    per = Perception()
    t = 0.0
    while not task.done and t < 10.0 * trials:
        ev = task.step(t, {"papac": agent.position, "other": (other.x, other.y, 0.0)})
        for e in ev:
            if e.kind == "block_start":
                agent.seat(seat_for(task, "papac"), place_at_rest=True)
                other.seat(seat_for(task, "other"), place_at_rest=True)
            if e.kind == "trial_start":
                agent.new_trial()
        fill_perception(per, "papac", task, hand_of(other), present=present)
        agent.step(per)
        t += P.dt
    return task, agent


def test_alone_picks_every_disc_and_never_passes_even_far_targets():
    far_corner = Layout(target_x=0.8, target_y=(0.1, 0.25, 0.42, 0.58, 0.83))
    task, agent = _solo_or_paired(present=False, trials=6, targets=4, layout=far_corner)
    assert task.trials_completed == 6
    assert all(r.first_picker == "papac" and not r.passes for r in task.records)
    assert agent.passes == 0


def test_with_a_coactor_far_targets_are_passed():
    # The parked co-actor never picks the disc up, so a passed trial is abandoned; what
    # matters here is that PAPAc passes (lifts at the pass location) at least once.
    # Target 4 moved to the far corner: d_p ~ 0.8 m, alpha_p well below -alpha_c.
    far_corner = Layout(target_x=0.8, target_y=(0.1, 0.25, 0.42, 0.58, 0.83))
    task, agent = _solo_or_paired(present=True, trials=3, targets=4, layout=far_corner)
    passes = [p for r in task.records for p in r.passes]
    assert passes and all(p[1] == "papac" for p in passes)
    # Released near PAPAc's pass location for side A.
    cx, cy = P.agent.passing.centre_A
    for _, _, x, y in passes:
        assert math.hypot(x - cx, y - cy) < 0.25


def _approach_speed(slowing: bool) -> float:
    params = dataclasses.replace(P.agent, speed=dataclasses.replace(P.agent.speed, obstacle_slowing=slowing))
    a = _agent(params)
    a.seat(Seat("A", (0.3, 0.15), (0.0, 0.0)), place_at_rest=True)
    a.phi = math.pi  # heading -x toward the disc
    per = Perception(
        disc=Disc.FREE, disc_x=-0.6, disc_y=0.15, coactor_present=True, coactor_known=True, co_vx=1.5, co_vy=0.0
    )
    a.x_s = -1.0
    for _ in range(600):
        per.co_x, per.co_y = a.x - 0.12, a.y + 0.05  # a hand rushing at it from just ahead
        a.step(per)
    return a.v


def test_velocity_term_slows_the_hand_when_an_obstacle_approaches():
    assert _approach_speed(True) < 0.5 * _approach_speed(False)


def test_stale_coactor_freezes_the_pick_decision():
    a = _agent()
    a.seat(Seat("A", (0.3, 0.15), (0.0, 0.0)), place_at_rest=True)
    per = Perception(
        disc=Disc.FREE, disc_x=-0.6, disc_y=0.42, coactor_present=True, coactor_known=False, co_x=-0.6, co_y=0.45
    )
    a.x_s = 0.7
    for _ in range(500):
        a.step(per)
    assert a.x_s == 0.7 and a.goal == Goal.REST
    per.coactor_known = True  # fresh again: the co-actor is right at the disc, so stay out
    for _ in range(500):
        a.step(per)
    assert a.x_s > 0.9


def _both_waiting(impatience: float) -> bool:
    """Two PAPAcs equidistant from a disc, both in the leave-it mode: does anyone go?"""
    dp = dataclasses.replace(P.agent.decision, impatience=impatience)
    params = dataclasses.replace(P.agent, decision=dp)
    a, b = _agent(params), _agent(params, seed=1)
    a.seat(Seat("A", (0.0, 0.2), (0.0, 0.0)), place_at_rest=True)
    b.seat(Seat("B", (0.0, 0.6), (0.0, 0.0)), place_at_rest=True)
    a.x_s = b.x_s = 1.0
    pa = Perception(disc=Disc.FREE, disc_x=0.0, disc_y=0.4, coactor_present=True, coactor_known=True)
    pb = Perception(disc=Disc.FREE, disc_x=0.0, disc_y=0.4, coactor_present=True, coactor_known=True)
    for _ in range(8000):
        pa.co_x, pa.co_y, pb.co_x, pb.co_y = b.x, b.y, a.x, a.y
        a.step(pa)
        b.step(pb)
        if a.goal == Goal.PICKUP or b.goal == Goal.PICKUP:
            return False
    return True


def test_impatience_breaks_the_symmetric_both_wait_deadlock():
    assert _both_waiting(impatience=0.0)  # eq 9 alone: both wait forever in the bistable band
    assert not _both_waiting(impatience=P.agent.decision.impatience)


def test_heading_reset_option_snaps_heading_to_new_goal():
    params = dataclasses.replace(P.agent, heading=dataclasses.replace(P.agent.heading, reset_on_subgoal=True))
    for prm, expect_zero in ((params, True), (P.agent, False)):
        a = _agent(prm)
        a.seat(Seat("A", (0.3, 0.15), (0.0, 0.0)), place_at_rest=True)
        a.x_s = -1.0
        a.step(Perception(disc=Disc.FREE, disc_x=-0.6, disc_y=0.42, coactor_present=False))
        assert a.submovements == [] and a._current is not None
        assert (a._current.heading_error0 < 0.01) == expect_zero
