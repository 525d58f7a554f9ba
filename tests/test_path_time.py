"""The arm's time-optimal bound on a tool path (bridges/motion/path_time.py)."""

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest

from bridges.motion import path_time as pt
from bridges.motion.drivers.base import JointLimits
from bridges.motion.drivers.sim_arm import SimArm
from papac_net.task.record import TrialRecord


def bang_bang(distance: float, v: float, a: float) -> float:
    """Rest-to-rest time (s) over ``distance`` at speed limit v and acceleration limit a."""
    if distance >= v * v / a:
        return distance / v + v / a
    return 2.0 * math.sqrt(distance / a)


@pytest.mark.parametrize("distance", [0.05, 0.4, 3.0])
def test_one_joint_on_a_straight_path_takes_the_bang_bang_time(distance):
    q = np.linspace(0.0, distance, 41)[:, None]
    t = pt.fastest_time(q, [2.0], [10.0])
    assert t == pytest.approx(bang_bang(distance, 2.0, 10.0), rel=0.01)


def test_a_path_entered_or_left_moving_takes_less():
    q = np.linspace(0.0, 3.0, 61)[:, None]
    rest = pt.fastest_time(q, [2.0], [10.0])
    # Entered at full speed: no run-up, only the stop (d / v + v / (2 a)); left at full
    # speed too: d / v.  A speed above the limit is lowered to what the limits allow.
    assert pt.fastest_time(q, [2.0], [10.0], (2.0, 0.0)) == pytest.approx(3.0 / 2.0 + 2.0 / 20.0, rel=0.01)
    assert pt.fastest_time(q, [2.0], [10.0], (2.0, 2.0)) == pytest.approx(3.0 / 2.0, rel=0.01)
    assert pt.fastest_time(q, [2.0], [10.0], (9.0, 0.0)) < rest


def test_end_speeds_are_the_timed_paths_own():
    samples = [(0.01 * k, 0.3 * (0.01 * k), 0.0, 0.0) for k in range(11)]  # 0.3 m/s for 0.1 s
    samples += [(0.1 + 0.01 * k, 0.03 + 0.1 * (0.01 * k), 0.0, 0.0) for k in range(1, 11)]  # then 0.1 m/s
    first, last = pt.end_speeds(samples)
    assert first == pytest.approx(0.3) and last == pytest.approx(0.1)
    assert pt.end_speeds(samples[:1]) == (0.0, 0.0)


def test_the_slowest_joint_sets_the_time_and_the_time_scales_with_the_limits():
    # Joint 1 moves twice as far as joint 0 at the same limits: it alone sets the time.
    q = np.stack([np.linspace(0.0, 1.0, 51), np.linspace(0.0, 2.0, 51)], axis=1)
    t = pt.fastest_time(q, [3.0, 3.0], [20.0, 20.0])
    assert t == pytest.approx(bang_bang(2.0, 3.0, 20.0), rel=0.01)
    # Half the speed and a quarter of the acceleration: the same motion at half the pace.
    assert pt.fastest_time(q, [1.5, 1.5], [5.0, 5.0]) == pytest.approx(2.0 * t, rel=0.01)
    assert pt.fastest_time(q[:1], [1.0, 1.0], [1.0, 1.0]) == 0.0


def test_half_a_turn_round_the_ur5e_base_is_bound_by_its_pan():
    arm = SimArm("A")
    bx, by, _ = arm.base_pose
    th = np.linspace(-0.3, -0.3 + math.pi, 200)
    jl = arm.joint_limits
    expected = bang_bang(math.pi, jl.max_velocity[0], jl.max_acceleration[0])
    for r in (0.35, 0.5):
        circle = np.stack([bx + r * np.cos(th), by + r * np.sin(th), np.full_like(th, 0.1)], axis=1)
        t, end = pt.path_time(arm, circle)
        # Only the pan turns (pi rad), so the pan's bang-bang time, whatever the radius.
        assert t == pytest.approx(expected, rel=0.01), r
        assert math.dist(arm.fk(end), circle[-1]) < 1e-3
    # A straight 0.3 m across the resting region turns the pan far less: faster.
    line = np.array([[0.15, 0.1, 0.05], [0.45, 0.1, 0.05]])
    assert pt.path_time(arm, line)[0] < 0.5 * expected


class _Flipping:
    """One joint whose IK jumps by 2 pi past x = 0.5 (as a pan does at the end of its range)."""

    joint_limits = JointLimits((-10.0,), (10.0,), (1.0,), (4.0,), (100.0,), (5.0,), (200.0,), (1.0,))

    def joints(self):
        return (0.0,)

    def ik(self, p, near_q):
        return (p[0] + (2.0 * math.pi if p[0] > 0.5 else 0.0),)


def test_a_path_the_ik_jumps_on_gets_no_bound():
    t, _ = pt.path_time(_Flipping(), [(0.0, 0.0, 0.0), (1.0, 0.0, 0.0)])
    assert math.isnan(t)
    t, _ = pt.path_time(_Flipping(), [(0.0, 0.0, 0.0), (0.4, 0.0, 0.0)])
    assert t == pytest.approx(bang_bang(0.4, 1.0, 4.0), rel=0.02)


def test_resample_keeps_the_ends_and_spaces_the_points():
    p = pt.resample([(0.0, 0.0, 0.0), (0.1, 0.0, 0.0), (0.1, 0.105, 0.0)], 0.02)
    assert np.allclose(p[0], 0.0) and np.allclose(p[-1], (0.1, 0.105, 0.0))
    # 0.205 m of path: every 0.02 m, the last 5 mm joined to the step before.
    steps = np.linalg.norm(np.diff(p, axis=0), axis=1)
    assert len(p) == 11 and np.all(steps <= 0.025 + 1e-12) and steps[-1] > 0.02
    assert len(pt.resample([(1.0, 2.0, 3.0)] * 3)) == 1


def trial(first, picks, passes, t_end=10.0, completed=True, practice=False, path=None):
    rec = TrialRecord(1, 0, 2, 0.4, {"papac": "A", "human": "B"}, 0.0, first_picker=first)
    rec.picks, rec.passes, rec.completed, rec.t_end, rec.practice = picks, passes, completed, t_end, practice
    rec.paths = {"papac": path or [], "human": []}
    return rec


def test_the_agent_moves_the_task_on_in_its_reaches_and_carries():
    mv = pt.movements
    alone = trial("papac", [(2.0, "papac")], [])
    assert mv(alone, "papac") == [pt.Movement("reach", 0.0, 2.0), pt.Movement("carry", 2.0, 10.0)]
    assert mv(alone, "human") == []
    passed = trial("papac", [(2.0, "papac"), (6.0, "human")], [(4.0, "papac", 0.3, 0.5)])
    assert mv(passed, "papac") == [pt.Movement("reach", 0.0, 2.0), pt.Movement("carry", 2.0, 4.0)]
    assert mv(passed, "human") == [pt.Movement("reach", 4.0, 6.0), pt.Movement("carry", 6.0, 10.0)]
    given = trial("human", [(1.5, "human"), (5.0, "papac")], [(3.0, "human", 0.3, 0.3)])
    assert mv(given, "papac") == [pt.Movement("reach", 3.0, 5.0), pt.Movement("carry", 5.0, 10.0)]
    assert mv(trial("papac", [(2.0, "papac")], [], completed=False), "papac") == []


def test_the_run_figures_put_each_movement_at_its_bound():
    arm = SimArm("A")
    # PAPAc reaches from its rest to a point and carries on to another, both straight
    # and slow (0.1 m/s): far slower than the arm can.
    a, b, c = (0.3, 0.15, 0.0), (0.1, 0.5, 0.0), (0.5, 0.6, 0.0)

    def leg(p, q, t0, t1, n=50):
        return [(t0 + (t1 - t0) * k / n, *(x + (y - x) * k / n for x, y in zip(p, q))) for k in range(n + 1)]

    t_pick = math.dist(a, b) / 0.1
    t_end = t_pick + math.dist(b, c) / 0.1
    path = leg(a, b, 0.0, t_pick) + leg(b, c, t_pick, t_end)[1:]
    rec = trial("papac", [(t_pick, "papac")], [], t_end=t_end, path=path)
    other = trial("human", [(1.0, "human")], [], t_end=3.0)  # PAPAc took no part: as measured
    practice = trial("papac", [(t_pick, "papac")], [], t_end=t_end, path=path, practice=True)
    f = pt.movement_bounds([rec, other, practice], {"A": arm})
    # The reach and the carry leave and arrive at 0.1 m/s.
    reach, _ = pt.path_time(arm, [p[1:] for p in path if p[0] <= t_pick], speeds=(0.1, 0.1))
    carry, _ = pt.path_time(arm, [p[1:] for p in path if p[0] >= t_pick], speeds=(0.1, 0.1))
    assert reach < pt.path_time(arm, [p[1:] for p in path if p[0] <= t_pick])[0]
    assert f["agent_reach_bound_s"] == pytest.approx(reach, rel=0.02)
    assert f["agent_carry_bound_s"] == pytest.approx(carry, rel=0.02)
    assert 0.0 < reach < t_pick and 0.0 < carry < t_end - t_pick
    assert f["movements_bounded"] == 2 and f["movements_unbounded"] == 0 and f["movements_over_bound"] == 0
    assert f["trial_time_bound_mean_s"] == pytest.approx((reach + carry + 3.0) / 2.0, rel=0.02)
    assert f["movement_time_s"] == pytest.approx(t_end)
    assert f["movement_bound_ratio_max"] == pytest.approx(max(reach / t_pick, carry / (t_end - t_pick)), rel=0.02)
    # The same path recorded as driven at 3 m/s, faster than the arm can go:
    # both stretches are over their bounds, and counted.
    quick = [(t / 30.0, *p) for t, *p in path]
    fast = trial("papac", [(t_pick / 30.0, "papac")], [], t_end=t_end / 30.0, path=quick)
    f = pt.movement_bounds([fast], {"A": arm})
    assert f["movements_over_bound"] == 2 and f["movement_bound_ratio_max"] > 1.0, f
    # No arm for the side PAPAc sat at: nothing bounded, the trials as measured.
    none = pt.movement_bounds([rec, other], {"B": arm})
    assert none["movements_bounded"] == 0 and none["trial_time_bound_mean_s"] == pytest.approx((t_end + 3.0) / 2)
    assert math.isnan(none["agent_reach_bound_s"])


def test_the_command_names_a_folder_it_cannot_bound(tmp_path, capsys):
    with pytest.raises(SystemExit, match="no trials.jsonl"):
        pt.main([str(tmp_path)])
    (tmp_path / "trials.jsonl").write_text("")
    (tmp_path / "bridge-stats.json").write_text(json.dumps({"driver": "avatar", "driver_options": {}}))
    with pytest.raises(SystemExit, match="'avatar' is not a joint-space arm"):
        pt.main([str(tmp_path)])
    # A run without a bridge's stats is taken for the simulated arm, and one without
    # trials has no figures (null), not an error.
    (tmp_path / "bridge-stats.json").unlink()
    pt.main([str(tmp_path), "--arm", "panda"])
    out = json.loads(capsys.readouterr().out)
    assert out["movements_bounded"] == 0 and out["trial_time_bound_mean_s"] is None


def test_a_driver_the_watch_cannot_build_costs_the_bound_not_the_summary(tmp_path):
    from bridges.motion.checker import StreamChecker
    from bridges.motion.watch import bridge_summary

    stats = {"counters": {"protective_stops": 0}, "tracking_error_p99_m": 1e-4, "driver": "sim-arm"}
    (tmp_path / "bridge-stats.json").write_text(json.dumps({**stats, "driver_options": {"arm": "x"}}))
    checker = StreamChecker(0.001, (1.0,) * 3, (10.0,) * 3, (100.0,) * 3, 0.1)
    out = bridge_summary(tmp_path, SimpleNamespace(checker=checker, agent="papac"))
    assert out["protective_stops"] == 0 and out["tracking_error_p99_m"] == 1e-4
    assert "arm" in out["movement_bound_error"] and "trial_time_bound_mean_s" not in out
