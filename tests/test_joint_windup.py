"""Joint goals the arm reaches without a wind-up (JointSmoother._reachable_speed).

A joint goal with a velocity the joint cannot reach over the distance left is planned by
ruckig as a loop: away from the goal and back, for a run-up.  Joints winding up while the
others do not take the tool off the Cartesian path, above and below the table.  The cap
on each joint's goal speed is checked on its own, then on sharp turns of the setpoint
stream (the turns PAPAc makes at the disc and the targets), through the real kinematics of
both simulated arms and ruckig, against the same smoother with the cap taken out.
"""

import math

import pytest

from bridges.motion.drivers.sim_arm import SimArm
from bridges.motion.drivers.sim_panda import SimPanda
from bridges.motion.joint_smoother import REACH_SLACK_RAD, JointSmoother
from bridges.motion.stopping import stoppable_speed

RATE = 120.0  # Hz: the agent's setpoint rate


def _smoother(arm_cls=SimArm) -> JointSmoother:
    return JointSmoother(arm_cls("A"), dt=0.001)


def _set_joint(sm: JointSmoother, i: int, q: float, qd: float, qdd: float = 0.0) -> None:
    """Put joint ``i`` of the smoother's command at (q, qd, qdd), the others as they are."""
    qs, qds, qdds = (list(x) for x in sm.joint_state)
    qs[i], qds[i], qdds[i] = q, qd, qdd
    sm._q, sm._qd, sm._qdd = tuple(qs), tuple(qds), tuple(qdds)


def test_a_joint_at_rest_on_its_goal_can_arrive_only_at_rest():
    sm = _smoother()
    q = sm.joint_state[0][0]
    assert sm._reachable_speed(0, q, +1.0) == 0.0
    assert sm._reachable_speed(0, q, -1.0) == 0.0


def test_the_run_up_ahead_sets_the_speed_and_one_behind_is_no_run_up():
    sm = _smoother()
    jl = sm.joint_limits
    a, j = jl.max_acceleration[0], jl.max_jerk[0]
    q = sm.joint_state[0][0]
    # At rest, 0.2 rad ahead: the speed a start from rest reaches over 0.2 rad.
    assert sm._reachable_speed(0, q + 0.2, +1.0) == pytest.approx(stoppable_speed(0.2, a, j))
    # The same goal asked to be passed the other way: it lies behind that sense of motion.
    assert sm._reachable_speed(0, q + 0.2, -1.0) == 0.0
    # Moving toward it already: more than from rest, and at least the speed it has.
    _set_joint(sm, 0, q, 1.0)
    moving = sm._reachable_speed(0, q + 0.2, +1.0)
    assert moving > stoppable_speed(0.2, a, j) and moving >= 1.0
    # Moving away from it: it has to stop first, which uses up run-up.
    _set_joint(sm, 0, q, -0.5)
    assert sm._reachable_speed(0, q + 0.2, +1.0) < stoppable_speed(0.2, a, j)
    # Accelerating toward it counts as the speed it will have once the acceleration is out.
    _set_joint(sm, 0, q, 0.5)
    coasting = sm._reachable_speed(0, q + 0.2, +1.0)
    _set_joint(sm, 0, q, 0.5, 10.0)
    assert sm._reachable_speed(0, q + 0.2, +1.0) > coasting


def test_a_joint_just_past_its_goal_may_still_arrive_moving_on():
    sm = _smoother()
    q = sm.joint_state[0][0]
    _set_joint(sm, 0, q, 1.0)
    # A hair past (rounding, the servo): still moving on at about the speed it has.
    assert sm._reachable_speed(0, q - 0.5 * REACH_SLACK_RAD, +1.0) > 0.9
    # Clearly past: arrive at rest rather than loop back round to it.
    assert sm._reachable_speed(0, q - 2.0 * REACH_SLACK_RAD, +1.0) == 0.0


def _u_turn(start, heading, v, radius, legs=0.12):
    """Setpoints (p m, v m/s) at RATE of a straight leg, a half circle turning left, and the leg back."""
    x, y = start
    arc = math.pi * radius
    total = 2 * legs + arc
    cx, cy = (
        x + legs * math.cos(heading) - radius * math.sin(heading),
        y + legs * math.sin(heading) + radius * math.cos(heading),
    )
    out = []
    for k in range(int(total / v * RATE) + 60):
        s = min(k / RATE * v, total)
        speed = v if s < total else 0.0
        if s <= legs:
            px, py, h = x + s * math.cos(heading), y + s * math.sin(heading), heading
        elif s <= legs + arc:
            a = (s - legs) / radius
            px, py, h = cx + radius * math.sin(heading + a), cy - radius * math.cos(heading + a), heading + a
        else:
            e = s - legs - arc
            h = heading + math.pi
            px = x + legs * math.cos(heading) - 2 * radius * math.sin(heading) + e * math.cos(h)
            py = y + legs * math.sin(heading) + 2 * radius * math.cos(heading) + e * math.sin(h)
        out.append(((px, py, 0.0), (speed * math.cos(h), speed * math.sin(h), 0.0)))
    return out


def _worst_height(arm_cls, stream, capped: bool) -> float:
    """The tool point's largest |z| (m) off the table's plane while the smoother follows ``stream``."""
    sm = _smoother(arm_cls)
    sm.reset(stream[0][0])
    if not capped:
        sm._reachable_speed = lambda i, goal, w: math.inf  # the control: goals as the IK gives them
    worst = 0.0
    for k in range(int(len(stream) / RATE * 1000) + 1000):  # and a second on the end
        p, v = stream[min(int(k * RATE / 1000), len(stream) - 1)]
        worst = max(worst, abs(sm.step(p, v, 1.0).p[2]))
    assert sm.error_count == 0
    assert math.dist(sm.state.p, stream[-1][0]) < 1e-6  # the turn is completed, at rest on its end
    return worst


@pytest.mark.parametrize(
    "arm_cls, starts, share",
    [
        # Turns where each arm is stretched or near its base: in a replay of the whole loop's
        # setpoints the Panda-like arm's command rose 6.7 cm turning at (0.58, 0.24).
        (SimArm, [(0.3, 0.15), (0.4, 0.4)], 0.7),
        (SimPanda, [(0.45, 0.24), (0.5, 0.15)], 0.85),
    ],
)
def test_sharp_turns_keep_the_tool_nearer_the_table_than_wound_up_joints_do(arm_cls, starts, share):
    capped, control = [], []
    for start in starts:
        for heading in (0.0, math.pi / 2, math.pi, -math.pi / 2):
            for v, radius in ((0.5, 0.04), (0.8, 0.06)):
                stream = _u_turn(start, heading, v, radius)
                capped.append(_worst_height(arm_cls, stream, True))
                control.append(_worst_height(arm_cls, stream, False))
    # Over the 16 turns the tool strays less off the plane in all, and at its worst.
    assert sum(capped) < share * sum(control), (sum(capped), sum(control))
    assert max(capped) < max(control), (max(capped), max(control))


def test_the_cost_benchmark_times_both_arms_against_the_uncapped_baseline():
    from bridges.motion.bench import measure_joint_smoother_cost

    cost = measure_joint_smoother_cost(repeats=1)
    for arm in ("SimArm", "SimPanda"):
        for label in ("capped", "uncapped"):
            row = cost[f"{arm} {label}"]
            assert 0.0 < row["median_us"] <= row["p99_us"] <= row["max_us"]
        ratio = cost[f"{arm} ratio"]
        assert ratio["median"] == cost[f"{arm} capped"]["median_us"] / cost[f"{arm} uncapped"]["median_us"]
