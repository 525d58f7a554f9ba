"""Where PAPAc's time goes with an arm (``bridges.motion.pace``): the model's own pace with
a perfect hand, round an arm's keep-out zone, and the arm's bound on the arm's paths."""

import math

from bridges.motion.drivers.sim_arm import SimArm
from bridges.motion.pace import arm_bound, model_reach_and_carry, reach_and_carry

SCENE = (0.418, 1)  # disc y (m), target index: a carry across the table past the UR5e's base


def _length(run, after_pick: bool) -> float:
    pts = [x[1:3] for x in run.path if (x[0] >= run.reach_s) == after_pick]
    return sum(math.dist(a, b) for a, b in zip(pts, pts[1:]))


def test_the_arms_base_slows_the_models_carry_and_the_leashed_hand_stays_out_of_it():
    ko = SimArm("A").keep_out
    straight = model_reach_and_carry(*SCENE)
    round_ = model_reach_and_carry(*SCENE, keep_out=ko)
    leashed = model_reach_and_carry(*SCENE, keep_out=ko, leashed=True)
    for run in (straight, round_, leashed):
        assert None not in run[:2], run[:2]
        # A perfect hand's path is the model's own: on the table throughout these scenes.
        assert all(x[3] == 0.0 for x in run.path), max(abs(x[3]) for x in run.path)
    # Measured: 1.62 s and 1.56 m straight, 1.86 s and 1.38 m round the base (2.22 s and
    # 2.18 m when the hand turned at speed after the pick: keepout.turn_slowing).
    assert straight.carry_s + 0.1 < round_.carry_s < straight.carry_s + 0.4
    assert _length(round_, True) < _length(straight, True) + 0.1
    # papac sim's model crosses the zone; on the leash the hand keeps out of it.
    closest = [min(math.hypot(x[1] - ko.cx, x[2] - ko.cy) for x in r.path) for r in (straight, leashed)]
    assert closest[0] < ko.radius <= closest[1], closest


def test_the_arms_bound_on_its_own_paths_is_below_what_it_took():
    run = reach_and_carry(SimArm, *SCENE)
    assert None not in run[:2], run[:2]
    b_reach, b_carry = arm_bound(SimArm, run)
    assert 0.3 * run.reach_s < b_reach < run.reach_s, (b_reach, run.reach_s)
    assert 0.3 * run.carry_s < b_carry < run.carry_s, (b_carry, run.carry_s)
    # The path is the commanded tool point's, at the agent's period, from the start.
    assert run.path[0][0] == 0.0 and all(b[0] > a[0] for a, b in zip(run.path, run.path[1:]))
    assert run.path[-1][0] >= run.reach_s + run.carry_s - 0.01


def test_a_leashed_model_on_a_perfect_hand_completes_and_an_unfinished_run_has_no_bound():
    ko = SimArm("A").keep_out
    run = model_reach_and_carry(*SCENE, keep_out=ko, leashed=True)
    assert None not in run[:2], run[:5]
    short = model_reach_and_carry(*SCENE, keep_out=ko, seconds=0.5)
    assert short.reach_s is None and short.carry_s is None
    assert all(math.isnan(b) for b in arm_bound(SimArm, short))


def test_a_scene_on_side_b_is_its_mirror_image():
    from bridges.motion.drivers.sim_panda import SimPanda

    # The Panda stands at the table's end, square to both sides: its scene mirrored onto
    # side B is the same task, y mirrored, and takes about the same time.
    a = reach_and_carry(SimPanda, *SCENE)
    b = reach_and_carry(SimPanda, *SCENE, side="B")
    assert b.side == "B" and None not in b[:2]
    assert abs(b.reach_s - a.reach_s) < 0.05 and abs(b.carry_s - a.carry_s) < 0.05
    width, target_radius = 0.836, 0.03
    assert math.dist((a.path[-1][1], width - a.path[-1][2]), b.path[-1][1:3]) < 2 * target_radius
    assert b.path[0][2] > width / 2 > a.path[0][2]  # from side B's resting region, not side A's
    # The UR5e's base is on PAPAc's edge, so on side B it is on the other edge too: the
    # scene still ends, and the bound reads that side's arm.
    u = reach_and_carry(SimArm, *SCENE, side="B")
    assert None not in u[:2] and all(math.isfinite(x) for x in arm_bound(SimArm, u))
