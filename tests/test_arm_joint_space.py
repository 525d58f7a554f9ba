"""Joint-space smoothing for an arm driver: kinematics, joint limits, stops, tracking, SSM.

The real parts throughout: the MuJoCo UR5e-like arm (its IK, FK and physics), ruckig's
joint trajectories through ``JointSmoother`` and ``BridgeCore``, checked from outside:
the joint limits from the commanded joint stream and from the simulation's joint
velocities, the stopping bound by braking for real, the separation against the arm's
simulated (actual) tool point.
"""

import math
import random
from types import SimpleNamespace

import numpy as np
import pytest

from bridges.motion.bridge import BridgeConfig, BridgeCore
from bridges.motion.checker import StreamChecker
from bridges.motion.drivers.base import Driver, JointDriver
from bridges.motion.drivers.sim_arm import SimArm, default_base_pose, make
from bridges.motion.joint_smoother import JointSmoother
from bridges.motion.limits import MotionLimits
from bridges.motion.node import MotionLoop
from bridges.motion.separation import SeparationConfig

DT = 0.001
SSM = SeparationConfig()
CZ = SSM.intrusion_distance_m + SSM.human_uncertainty_m + SSM.robot_uncertainty_m
SOLO = BridgeConfig(require_human=False)
# A tour over the task's points, routed round the base on the table side (as the agent
# does), with 0.8-1.2 s minimum-jerk legs: fast enough that joint limits bind.
TOUR = [
    ((0.3, 0.15, 0.0), 0.0),
    ((0.1, 0.45, 0.08), 0.9),
    ((-0.6, 0.418, 0.0), 0.9),
    ((0.0, 0.6, 0.1), 1.0),
    ((0.6, 0.7524, 0.0), 0.9),
    ((0.33, 0.53, 0.05), 0.8),
    ((0.3, 0.15, 0.0), 1.0),
]


def _min_jerk(a, b, s):
    s = min(max(s, 0.0), 1.0)
    f = 10 * s**3 - 15 * s**4 + 6 * s**5
    df = 30 * s**2 - 60 * s**3 + 30 * s**4
    return tuple(a[i] + (b[i] - a[i]) * f for i in range(3)), df


def _tour_setpoints(tour=TOUR, rate=120.0, hold=0.4):
    """(time, p, v) setpoints of the tour at ``rate`` Hz, holding ``hold`` s after each leg."""
    out, t = [], 0.0
    for (a, _), (b, dur) in zip(tour, tour[1:]):
        n = int((dur + hold) * rate)
        for k in range(n):
            s = k / rate / dur
            p, df = _min_jerk(a, b, s)
            v = tuple((b[i] - a[i]) * df / dur if s < 1 else 0.0 for i in range(3))
            out.append((t + k / rate, p, v))
        t += n / rate
    return out


def assert_within_joint_limits(cmds, jl):
    """ruckig's own output, checked from the joint stream alone: velocity, acceleration, and jerk
    as the difference of consecutive accelerations, and the joint range; and the limits bound
    (some joint reached its speed limit)."""
    q = np.array([c.joints[0] for c in cmds])
    qd = np.array([c.joints[1] for c in cmds])
    qdd = np.array([c.joints[2] for c in cmds])
    tol = 1 + 1e-6
    assert np.all(np.abs(qd) <= np.array(jl.max_velocity) * tol + 1e-9)
    assert np.all(np.abs(qdd) <= np.array(jl.brake_acceleration) * tol + 1e-9)
    assert np.all(np.abs(np.diff(qdd, axis=0)) / DT <= np.array(jl.brake_jerk) * tol + 1e-6)
    assert np.all(q >= np.array(jl.lower) - 1e-9) and np.all(q <= np.array(jl.upper) + 1e-9)
    assert np.max(np.abs(qd) / np.array(jl.max_velocity)) > 0.95


def _mirror(p):
    return (p[0], 0.836 - p[1], p[2])


def test_the_sim_arm_has_the_joint_space_capability_and_a_cartesian_driver_has_not():
    arm = SimArm("A")
    assert isinstance(arm, JointDriver) and isinstance(arm, Driver)
    assert len(arm.joint_names) == arm.joint_limits.dof == 6
    probe = SimpleNamespace(name="p", period_s=0.001, keep_out=None, start=id, command=id, actual=id, stop=id)
    assert isinstance(probe, Driver) and not isinstance(probe, JointDriver)
    with pytest.raises(ValueError, match="arm"):
        make("A", (0.3, 0.15, 0.0), 0.001, {"arm": "nonesuch"})
    assert isinstance(make("A", (0.3, 0.15, 0.0), 0.001, {"arm": "ur5e"}), SimArm)


@pytest.mark.parametrize("side", ["A", "B"])
def test_ik_fk_round_trip_over_the_workspace(side):
    """Serpentine over the table (the IK seeded from the previous answer, as the bridge does):
    FK of the IK is the point to 1e-9 m wherever the arm reaches tool-down, and the
    Jacobian's columns match finite differences of FK."""
    arm = SimArm(side)
    bx, by, _ = default_base_pose(side)
    q = list(arm.joints())
    checked = 0
    xs = np.linspace(-0.7, 0.7, 15)
    for zi, z in enumerate((0.0, 0.15, 0.3)):
        for yi, y in enumerate(np.linspace(0.03, 0.8, 12)):
            for x in xs if (yi + zi) % 2 == 0 else xs[::-1]:
                q = list(arm.ik((x, y, z), q))
                r = math.hypot(x - bx, y - by)
                assert all(lo <= a <= hi for a, lo, hi in zip(q, arm.joint_limits.lower, arm.joint_limits.upper))
                if 0.25 < r < 0.85:  # tool-down reach: folding limit inside, stretch outside
                    assert math.dist(arm.fk(q), (x, y, z)) < 1e-9, (x, y, z)
                    checked += 1
    assert checked > 300
    q = arm.ik((0.4, 0.5, 0.1), q)
    p, jac = arm.fk_jacobian(q)
    for i in range(6):
        h = 1e-6
        dq = list(q)
        dq[i] += h
        num = [(a - b) / h for a, b in zip(arm.fk(dq), p)]
        assert max(abs(num[r] - jac[r][i]) for r in range(3)) < 1e-5


def _drive(core, arm, setpoints, human=None, t0=100.0):
    """Runs the core with the arm in the loop at 1 kHz over the setpoints; returns the commands,
    the simulated joint velocities and the tracking errors."""
    cmds, qvel, track = [], [], []
    i, k = 0, 0
    t_end = setpoints[-1][0] + 0.5
    while k * DT < t_end:
        t = k * DT
        while i < len(setpoints) and setpoints[i][0] <= t:
            core.offer_setpoint(t0 + t, setpoints[i][1], setpoints[i][2])
            i += 1
        if human is not None:
            human(core, t0 + t, t)
        cmd = core.step(t0 + t, arm.actual())
        arm.command_joints(*cmd.joints)
        cmds.append(cmd)
        qvel.append(arm.data.qvel.copy())
        track.append(math.dist(cmd.p, arm.actual()))
        k += 1
    return cmds, np.array(qvel), np.array(track)


@pytest.mark.parametrize("side", ["A", "B"])
def test_joint_commands_keep_the_arm_limits_and_the_arm_follows_them(side):
    arm = SimArm(side)
    arm.start()
    core = BridgeCore(MotionLimits(), SeparationConfig(), SOLO, arm.actual(), arm=arm)
    tour = TOUR if side == "A" else [(_mirror(p), d) for p, d in TOUR]
    cmds, qvel, track = _drive(core, arm, _tour_setpoints(tour))
    jl = arm.joint_limits
    assert_within_joint_limits(cmds, jl)
    # The physics: the simulated joints stay within 2 % of the speed limit, and the tool
    # point follows the command within half a millimetre.
    assert np.all(np.abs(qvel) <= np.array(jl.max_velocity) * 1.02)
    assert np.percentile(track, 99) < 0.0005 and track.max() < 0.001, (np.percentile(track, 99), track.max())
    # The Cartesian view is FK of the joints, and its velocity is the derivative of it.
    p = np.array([c.p for c in cmds])
    v = np.array([c.v for c in cmds])
    assert np.max(np.abs((p[2:] - p[:-2]) / (2 * DT) - v[1:-1])) < 1e-3
    # Every setpoint reached: the tour ends at rest on its last point.
    assert math.dist(cmds[-1].p, tour[-1][0]) < 1e-6
    assert core.counters["ruckig_fallbacks"] == 0 and core.counters["step_errors"] == 0
    # The tool went round the base on the table side, as the setpoints did.
    bx, by, yaw = default_base_pose(side)
    tail = (math.cos(yaw), math.sin(yaw))
    for c in cmds[::10]:
        dx, dy = c.p[0] - bx, c.p[1] - by
        along, across = dx * tail[0] + dy * tail[1], -dx * tail[1] + dy * tail[0]
        assert not (along > 0.0 and abs(across) < 0.15), c.p


def test_braking_from_random_states_stays_within_the_reported_stopping_distance():
    """From 60 random moving states the real brake ends at the predicted stop point within
    T_s + one period, and the tool point never gets farther from where it was than B_s."""
    rng = random.Random(7)
    arm = SimArm("A")
    worst = 0.0
    for _ in range(60):
        sm = JointSmoother(arm, DT)
        target = (rng.uniform(-0.6, 0.6), rng.uniform(0.35, 0.8), rng.uniform(0.0, 0.3))
        tv = (rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-0.3, 0.3))
        for _ in range(rng.randint(30, 400)):
            sm.step(target, tv, rng.choice((1.0, 1.0, 0.6)))
        stop = sm.stopping()
        p0 = sm.state.p
        far, n = 0.0, 0
        while max(abs(x) for x in (*sm.joint_state[1], *sm.joint_state[2])) > 1e-9:  # rest, to rounding
            sm.brake()
            far = max(far, math.dist(sm.state.p, p0))
            n += 1
            assert n < 2000
        assert n * DT <= stop.time_s + DT + 1e-9
        assert math.dist(sm.state.p, stop.stop_point) < 1e-6
        assert far <= stop.distance_m + 1e-9, (far, stop.distance_m)
        if stop.distance_m > 0:
            worst = max(worst, far / stop.distance_m)
    assert worst > 0.5, "the bound is loose enough to test nothing"


def _charge(theta, speed, pursuit, seed, latency=0.03, start=(-0.5, 0.55, 0.1), vx=1.0, t_end=2.5):
    """A human hand charging the arm's actual tool point; the arm's setpoint keeps going
    along +x.  Tracker at 120 Hz, +-1 ms capture jitter, 5 % lost, ``latency`` +-2 ms.
    Returns (reached C + Z, violations: moving while within C + Z of the actual tool point)."""
    rng = random.Random(seed)
    arm = SimArm("A", start=start)
    arm.start()
    core = BridgeCore(MotionLimits(), SSM, BridgeConfig(tracker_latency_s=latency + 0.002), arm.actual(), arm=arm)
    u = (math.cos(theta), math.sin(theta), 0.0)
    human = [start[i] + 1.4 * u[i] for i in range(3)]
    hv = [-speed * x for x in u]
    history, deliveries, next_capture = [(0.0, tuple(human))], [], 0.0
    reached, violations = False, []
    prev = arm.actual()
    for k in range(int(t_end / DT)):
        t, now = k * DT, 100.0 + k * DT
        while next_capture <= t:
            tc = next_capture + rng.uniform(-0.001, 0.001)
            if rng.random() > 0.05:
                past = [hp for th, hp in history if th <= tc]
                deliveries.append((tc + latency + rng.uniform(-0.002, 0.002), past[-1] if past else history[0][1]))
            next_capture += 1 / 120
        deliveries.sort()
        while deliveries and deliveries[0][0] <= t:
            core.offer_human(now, deliveries.pop(0)[1])
        if k % 8 == 0:
            x = min(start[0] + vx * max(t - 0.6, 0.0), 0.6)
            core.offer_setpoint(now, (x, start[1], start[2]), (vx if 0.6 <= t and x < 0.6 else 0.0, 0.0, 0.0))
        cmd = core.step(now, arm.actual())
        arm.command_joints(*cmd.joints)
        act = arm.actual()
        speed_act, prev = math.dist(act, prev) / DT, act
        if t >= 0.6:
            if pursuit and k % 10 == 0:
                w = [a - b for a, b in zip(act, human)]
                n = math.sqrt(sum(x * x for x in w))
                hv = [speed * x / n for x in w]
            human = [human[i] + hv[i] * DT for i in range(3)]
        history.append((t + DT, tuple(human)))
        sep = math.dist(human, act)
        if sep <= CZ:
            reached = True
            if speed_act > 1e-3:
                violations.append((round(t, 3), round(sep, 3), speed_act))
            if sep < CZ - 0.05:
                break
    return reached, violations


@pytest.mark.parametrize("deg", [0, 90, 180, 270])
def test_a_charging_human_finds_the_arm_at_rest(deg):
    """SSM judges the nearer of the commanded and the simulated tool point with the stop the
    joints make: whenever the human's hand is within C + Z_d + Z_r of the arm's actual
    tool point, the arm is at rest (|v| <= 1 mm/s from the physics)."""
    reached_any = False
    for speed, pursuit in ((2.0, True), (2.0, False), (1.0, True)):
        reached, violations = _charge(math.radians(deg), speed, pursuit, seed=deg)
        assert not violations, violations[:3]
        reached_any |= reached
    assert reached_any, "no charge arrived: the scenario tests nothing"


def test_the_worse_of_actual_and_commanded_is_judged():
    """A measured tool point nearer the human than the command makes the monitor stop."""
    arm = SimArm("A")
    arm.start()
    cfg = BridgeConfig()
    core = BridgeCore(MotionLimits(), SSM, cfg, arm.actual(), arm=arm)
    human = (0.3, 0.6, 0.0)
    far = (0.3, 0.15, 0.0)  # the command's point: 0.45 m from the human
    near = (0.3, 0.5, 0.0)  # a measured point 0.1 m from the human, inside C + Z_d + Z_r
    for k in range(800):
        core.offer_human(100.0 + k * DT, human)
        core.offer_setpoint(100.0 + k * DT, far)
        cmd = core.step(100.0 + k * DT, arm.actual())
    assert cmd.mode == "tracking" and cmd.separation_m > 0.4
    cmd = core.step(100.0 + 800 * DT, near)
    assert cmd.mode == "protective_stop" and abs(cmd.separation_m - 0.1) < 1e-9


class _Outbox:
    def __init__(self) -> None:
        self.sent: list[dict] = []

    def send(self, **fields) -> None:
        self.sent.append(fields)


def test_the_motion_loop_commands_joints_publishes_them_and_relocates_the_arm():
    """MotionLoop with the sim arm: joint commands to the driver, the joint command and
    the joint limits on the wire (checked by the independent checker), and after a side
    change the new arm starts from its own pose."""
    made = []

    def new_driver(side):
        made.append(SimArm(side))
        return made[-1]

    first = new_driver("A")
    first.start()
    core = BridgeCore(MotionLimits(), SeparationConfig(), SOLO, first.actual(), arm=first)
    view = SimpleNamespace(sides={})
    boxes = (_Outbox(), _Outbox(), _Outbox())
    loop = MotionLoop(
        "papac",
        core,
        first,
        "A",
        new_driver,
        view,
        boxes,
        lambda now: None,
        4,
        SimpleNamespace(info=print, warning=print),  # fmt: skip
    )
    setpoints = _tour_setpoints(TOUR[:3])
    i = 0
    for k in range(int((setpoints[-1][0] + 0.3) / DT)):
        t = k * DT
        while i < len(setpoints) and setpoints[i][0] <= t:
            core.offer_setpoint(100.0 + t, setpoints[i][1], setpoints[i][2])
            i += 1
        loop.tick(100.0 + t)
    cmd_box, _, state_box = boxes
    limits = state_box.sent[-1]["joint_limits"]
    assert list(limits) == list(first.joint_names)
    checker = StreamChecker(DT, (2, 2, 1.2), (25, 25, 18), (600, 600, 400), CZ)
    checker.joint_limits(limits)
    for seq, m in enumerate(cmd_box.sent):
        assert set(m["joints"]) == set(first.joint_names)
        checker.command(seq, m["p"], m["vel"], m["acc"], m["joints"])
    assert checker.limit_violations == 0 and checker.unchecked == 0 and checker.samples == len(cmd_box.sent)
    assert checker.worst["v"] > 0.9  # the joint limits are what bound this stream
    assert max(loop.tracking) < 0.001
    # A side change: brake, relocate, and the new arm is commanded from its own pose.
    view.sides["papac"] = "B"
    for k in range(600):
        loop.tick(200.0 + k * DT)
    assert loop.relocations == 1 and loop.side == "B" and made[-1].side == "B"
    assert max(loop.tracking[-500:]) < 1e-3, "the new arm was sent the old side's joints"
    # A joint command that breaks a limit is caught by the checker.
    bad = dict(cmd_box.sent[-1]["joints"])
    name = first.joint_names[0]
    bad[name] = [bad[name][0], 2 * first.joint_limits.max_velocity[0], 0.0]
    checker.command(10**6, cmd_box.sent[-1]["p"], (0, 0, 0), (0, 0, 0), bad)
    assert checker.limit_violations == 1
