"""Tracking along the setpoints' joint path (``JointPath``, ``bridge.path_tracking``).

The reference point's rules on their own (pure: a polyline of joint configurations), then
the bridge core with the MuJoCo arms behind it, checked from outside: the joint stream's
limits, where the tool goes, how high a held disc rides.
"""

import math

import numpy as np
import pytest

from bridges.motion import pace
from bridges.motion.bridge import BridgeConfig, BridgeCore
from bridges.motion.drivers.sim_arm import SimArm
from bridges.motion.drivers.sim_panda import SimPanda
from bridges.motion.joint_path import CORNER_MIN, JointPath
from bridges.motion.limits import MotionLimits
from bridges.motion.separation import SeparationConfig
from bridges.motion.stopping import stop_from_speed

DT = 0.001
LIMITS = SimArm("A").joint_limits
VMAX = np.array(LIMITS.max_velocity)
Q0 = (0.0, -1.5, 1.5, -1.5, -1.5, 0.0)


def _along(q, dq, s):
    """``q`` moved ``s`` seconds at the speed limits along ``dq`` (a direction scaled by them)."""
    d = np.array(dq, dtype=float)
    d = d / np.max(np.abs(d) / VMAX)
    return tuple(np.array(q) + d * s)


def _run(path, steps, v_scale=1.0, end_rate=0.0, q_cmd=None):
    """Step the reference; its (sigma, rate) each period.  The command is on the reference unless given."""
    out = []
    for _ in range(steps):
        q = path.point(path.sigma)[0] if q_cmd is None else q_cmd
        path.step(v_scale, end_rate, q)
        out.append((path.sigma, path.rate))
    return np.array(out)


def test_the_reference_keeps_its_rate_and_stops_on_the_path_end():
    path = JointPath(LIMITS, DT)
    path.reset(Q0)
    for s in (0.1, 0.2, 0.3, 0.4):
        path.extend(_along(Q0, (1.0, 0.5, -0.5, 0.2, 0.0, 0.0), s))
    run = _run(path, 3000, v_scale=0.5)
    assert path.end == pytest.approx(0.4)
    assert np.all(run[:, 1] <= 0.5 + 1e-9) and run[:, 1].max() > 0.45  # the rate is the scaled limit's
    assert np.all(np.diff(run[:, 0]) >= -1e-12)  # never backwards
    assert path.sigma == pytest.approx(path.end) and path.rate < 1e-6
    q_end, _ = path.point(path.sigma)
    assert np.allclose(q_end, _along(Q0, (1.0, 0.5, -0.5, 0.2, 0.0, 0.0), 0.4))
    # A rate of 1 puts the path's limiting joint at its speed limit and no joint over it.
    _, d = path.point(0.2)
    assert np.max(np.abs(d) / VMAX) == pytest.approx(1.0)


def test_a_corner_is_passed_no_faster_than_its_turn_allows():
    path = JointPath(LIMITS, DT)
    path.reset(Q0)
    a = _along(Q0, (1.0, 0.0, 0.0, 0.0, 0.0, 0.0), 0.3)
    for k in range(1, 31):  # IK points 10 ms of travel apart, as the setpoints give them
        path.extend(_along(Q0, (1.0, 0.0, 0.0, 0.0, 0.0, 0.0), 0.01 * k))
    for k in range(1, 31):  # then a 31 degree turn in the joint space scaled by the speed limits
        path.extend(_along(a, (1.0, 0.6, 0.0, 0.0, 0.0, 0.0), 0.01 * k))
    corner = path._corner[30]
    assert CORNER_MIN < corner < 0.9, corner
    run = _run(path, 3000)
    at = int(np.argmax(run[:, 0] >= 0.3))
    # The rate's velocity interface follows the falling allowance with a lag: the corner is
    # passed above its rate, by a bounded factor (JointPath.step).
    assert corner * 0.8 < run[at - 1, 1] <= corner * 1.5, (run[at - 1, 1], corner)
    assert run[at - 1, 1] < 0.5 * run[:at, 1].max()  # slowed for it
    assert run[:, 1].max() > 0.95  # full rate on the straight before and after
    # No corner at all: the same path straight through runs faster.
    straight = JointPath(LIMITS, DT)
    straight.reset(Q0)
    straight.extend(_along(Q0, (1.0, 0.0, 0.0, 0.0, 0.0, 0.0), 0.6))
    run2 = _run(straight, 3000)
    assert np.argmax(run2[:, 0] >= 0.6 - 1e-9) < np.argmax(run[:, 0] >= path.end - 1e-9)


AHEAD = (1.0, 0.3, 0.0, 0.0, 0.0, 0.0)


def _running_ahead():
    """A straight path 1 s of sigma long along ``AHEAD``, its reference 0.3 s on, going."""
    path = JointPath(LIMITS, DT)
    path.reset(Q0)
    for k in range(1, 11):
        path.extend(_along(Q0, AHEAD, 0.1 * k))
    _run(path, 300, end_rate=1.0)
    return path


def test_a_setpoint_that_turns_back_cuts_the_path_where_the_reference_can_stop():
    path = _running_ahead()
    sigma, rate = path.sigma, path.rate
    assert rate > 0.5 and path.end == pytest.approx(1.0)
    back = _along(path.point(sigma)[0], AHEAD, -0.2)  # the setpoint came back behind the reference
    path.extend(back)
    stop = stop_from_speed(rate, path._stop_acc, path._stop_jerk)[1]
    # The tail it had turned away from is gone: the path now runs on to where the
    # reference can stop, then back to the new setpoint.
    assert path.end == pytest.approx(sigma + stop + 0.2 + stop, abs=0.02)
    assert path._corner[-2] == CORNER_MIN
    run = _run(path, 4000)
    assert run[:, 0].max() <= path.end + 1e-9
    assert np.allclose(path.point(path.sigma)[0], back, atol=1e-6)


def test_a_cusp_within_one_setpoints_way_is_passed_slowly_not_cut():
    # The same turn back, but from the kinematics (a point within one setpoint's way): the
    # path keeps its tail and passes the cusp at CORNER_MIN, instead of joining the
    # reference straight to the new point.
    path = _running_ahead()
    back = _along(path.point(path.sigma)[0], AHEAD, -0.2)
    path.extend(back, turn_back=False)
    assert path.end == pytest.approx(1.0 + (1.0 - path.sigma) + 0.2, abs=1e-6)
    assert path._corner[-2] == CORNER_MIN
    run = _run(path, 6000)
    assert np.all(np.diff(run[:, 0]) >= -1e-12) and np.allclose(path.point(path.sigma)[0], back, atol=1e-6)


def test_a_path_of_one_point_holds_the_reference_there():
    path = JointPath(LIMITS, DT)
    path.reset(Q0)
    path.extend(Q0)  # a setpoint where the arm already is adds no vertex
    run = _run(path, 50)
    assert path.end == 0.0 and np.all(run == 0.0)
    assert path.point(path.sigma)[0] == Q0


def test_a_command_that_lags_the_reference_is_waited_for():
    path = JointPath(LIMITS, DT)
    path.reset(Q0)
    path.extend(_along(Q0, (1.0, 0.0, 0.0, 0.0, 0.0, 0.0), 1.0))
    _run(path, 200)
    assert path.rate > 0.5
    run = _run(path, 300, q_cmd=Q0)  # the command stays where it was
    assert run[-1, 1] < 1e-3, run[-1]


def test_the_bridge_config_selects_path_tracking():
    for on in (False, True):
        arm = SimArm("A")
        arm.start()
        cfg = BridgeConfig(require_human=False, path_tracking=on)
        core = BridgeCore(MotionLimits(), SeparationConfig(), cfg, arm.actual(), arm=arm)
        assert (core._smoother._jpath is not None) is on


def _floor_run(floor, setpoints, q0=None, periods=1500):
    """The path-tracking smoother on the UR5e (side A) from ``q0`` (default its rest), each
    setpoint held for ``periods`` 1 ms periods: the lowest commanded tool z (m) and the
    command's tool point at the end of each setpoint."""
    from bridges.motion.joint_smoother import JointSmoother

    arm = SimArm("A")
    sm = JointSmoother(arm, DT, q0=q0, path=True, floor=floor)
    lowest, ends = 1.0, []
    for tp in setpoints:
        for _ in range(periods):
            p = sm.step(tp, (0.0, 0.0, 0.0), 1.0).p
            lowest = min(lowest, p[2])
        ends.append(p)
    return lowest, ends


# Beyond the UR5e's reach at the table's far corner: its IK's nearest reach droops 6.7 mm
# under the table, as the arm did in the loop before the joint path had a floor.
FAR = (0.82, 0.80, 0.0)


def test_the_joint_path_leads_no_lower_than_its_floor():
    arm = SimArm("A")
    q_near = arm.ik((0.62, 0.58, 0.0), arm.joints())  # in reach, on the way there
    _, (free_end,) = _floor_run(-math.inf, [FAR], q0=q_near)
    assert free_end[2] < -0.006  # without a floor the arm comes to rest down there
    _, (end,) = _floor_run(-0.002, [FAR], q0=q_near)
    # It went that way and came to rest above the floor, where a start is not braked.  (On
    # the way the tool dips under the path near the edge of reach: docs/fidelity.md.)
    assert end[2] > -0.002 - 5e-4
    assert math.dist(end[:2], free_end[:2]) < 0.05


def test_from_under_its_floor_the_joint_path_only_rises():
    arm = SimArm("A")
    q_far = arm.ik(FAR, arm.joints())
    z0 = arm.fk(q_far)[2]
    farther = (0.9, 0.85, 0.0)  # droops lower still
    assert arm.fk(arm.ik(farther, q_far))[2] < z0 - 1e-4
    lowest, (_,) = _floor_run(-0.002, [farther], q0=q_far)
    assert lowest > z0 - 1e-4  # no start from rest down here is taken further down
    back = (0.6, 0.6, 0.02)
    _, (_, end) = _floor_run(-0.002, [farther, back], q0=q_far)
    assert math.dist(end, back) < 1e-3  # and a setpoint in reach is reached


def _drive_tour(arm_cls, path_tracking):
    from tests.test_arm_joint_space import TOUR, _drive, _tour_setpoints

    arm = arm_cls("A")
    arm.start()
    cfg = BridgeConfig(require_human=False, path_tracking=path_tracking)
    core = BridgeCore(MotionLimits(), SeparationConfig(), cfg, arm.actual(), arm=arm)
    cmds, qvel, track = _drive(core, arm, _tour_setpoints(TOUR))
    return arm, core, cmds, qvel, track, TOUR


def test_path_tracking_keeps_the_joint_limits_and_ends_on_the_last_setpoint():
    from tests.test_arm_joint_space import assert_within_joint_limits

    arm, core, cmds, qvel, track, tour = _drive_tour(SimArm, True)
    assert_within_joint_limits(cmds, arm.joint_limits)
    assert np.percentile(track, 99) < 0.0005  # the physics follows the command
    assert math.dist(cmds[-1].p, tour[-1][0]) < 1e-3
    assert core.counters["ruckig_fallbacks"] == 0 and core.counters["step_errors"] == 0


# Four of the pace harness's scenes: across the disc's range and the targets, two of them
# from the resting region's corners.
SCENES = [pace.PACE_SCENES[i] for i in (1, 3, 5, 10)]


def _held_max(run):
    """The tool's highest z (m) while it holds the disc, leaving out the carry's last 0.3 s."""
    t0, t1 = run.reach_s + 0.05, run.reach_s + run.carry_s - 0.3
    return max(p[3] for p in run.path if t0 < p[0] < t1)


@pytest.mark.parametrize("arm_cls", [SimArm, SimPanda])
def test_a_held_disc_rides_on_the_path_and_the_arm_keeps_pace(arm_cls):
    """PAPAc alone at the table (the pace harness): along the joint path the tool carries the
    disc within the transit lift's centimetre, lower than towards the newest setpoint, with
    no workspace brake; the UR5e's reach and carry are faster, the Panda's at most 0.08 s
    slower a scene (docs/fidelity.md has the 16 scenes' figures)."""
    runs = {}
    for on in (False, True):
        cfg = BridgeConfig(require_human=False, path_tracking=on)
        runs[on] = [pace.reach_and_carry(arm_cls, dy, ti, rest, bridge=cfg) for dy, ti, rest in SCENES]
        assert all(r.carry_s is not None for r in runs[on])
    held = {on: max(_held_max(r) for r in runs[on]) for on in runs}
    assert held[True] < 0.013 and held[True] < held[False], held
    pace_s = {on: sum(r.reach_s + r.carry_s for r in runs[on]) for on in runs}
    assert pace_s[True] <= pace_s[False] + 0.08 * len(SCENES), pace_s
    if arm_cls is SimArm:
        assert pace_s[True] < pace_s[False] - 0.05 * len(SCENES), pace_s
    assert sum(r.brakes for r in runs[True]) == 0


@pytest.mark.parametrize("path_tracking", [False, True])
def test_a_start_from_under_the_table_at_the_edge_of_reach_is_not_braked(path_tracking):
    # Where a loop's UR5e sat in a brake-and-go cycle: at rest 1 cm under the table at the
    # far end of side A, the model sending setpoints where the hand is, on the table.  With
    # each joint braking on its own, the stop point lay micrometres under the hand on every
    # start and the guard braked it, each brake a little deeper (path tracking: 146 brakes in
    # 1.5 s; the default: 1).  Stopping together, along the way, it climbs out.
    q = (-1.2943, -0.32811, 0.5935, -1.75999, -1.5708, 0.0)
    arm = SimArm("A", start=(0.6558, 0.6244, 0.0))
    arm.start()
    for _ in range(1500):
        arm.command_joints(q, (0.0,) * 6, (0.0,) * 6)
    assert arm.actual()[2] < -0.0095  # seated under the table
    cfg = BridgeConfig(require_human=False, path_tracking=path_tracking)
    core = BridgeCore(MotionLimits(), SeparationConfig(), cfg, arm.actual(), arm=arm)
    for k in range(1500):
        t = 1000.0 + k * DT
        if k % 8 == 0:
            a = arm.actual()
            core.offer_setpoint(t, (a[0], a[1], 0.0), (0.0, 0.0, 0.0))
        cmd = core.step(t, arm.actual())
        arm.command_joints(*cmd.joints)
    assert core.counters["workspace_brakes"] == 0
    assert cmd.p[2] > -1e-3  # back on the table
