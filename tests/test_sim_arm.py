"""The simulated arm driver: model, kinematics, tracking, reach, limits, bad input.

All against the real MuJoCo model; the DH forward kinematics is recomputed here with
numpy, independently of the MJCF and of sim_arm's closed-form IK.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from bridges.motion.drivers import Driver, DriverError, check_vec3
from bridges.motion.drivers.sim_arm import (
    JOINT_SPEED_LIMIT,
    MODEL_PATH,
    REST_A,
    SimArm,
    default_base_pose,
    mirror,
)

JOINTS = ["shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3"]
LIMITS = [2 * math.pi, 2 * math.pi, math.pi, 2 * math.pi, 2 * math.pi, 2 * math.pi]
# UR5e standard DH (d, a, alpha), from UR's published table.
UR5E_DH = [
    (0.1625, 0.0, math.pi / 2),
    (0.0, -0.425, 0.0),
    (0.0, -0.3922, 0.0),
    (0.1333, 0.0, math.pi / 2),
    (0.0997, 0.0, -math.pi / 2),
    (0.0996, 0.0, 0.0),
]
ZERO = (0.0, 0.0, 0.0)


def dh_flange(q: np.ndarray, base_pose: tuple[float, float, float]) -> np.ndarray:
    """4x4 flange pose in the table frame: base pose (x, y, yaw) times the DH chain."""
    bx, by, yaw = base_pose
    t = np.eye(4)
    t[:3, :3] = [[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]]
    t[:3, 3] = (bx, by, 0.0)
    for (d, a, alpha), theta in zip(UR5E_DH, q):
        ct, st, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
        t = t @ np.array(
            [[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0, sa, ca, d], [0, 0, 0, 1]]
        )
    return t


def min_jerk(p0, p1, duration: float, dt: float) -> list[tuple[float, float, float]]:
    a, b = np.asarray(p0, float), np.asarray(p1, float)
    n = round(duration / dt)
    s = np.arange(1, n + 1) / n
    return [tuple(a + (b - a) * k) for k in 10 * s**3 - 15 * s**4 + 6 * s**5]


def tilt_deg(arm: SimArm) -> float:
    return math.degrees(math.acos(min(1.0, -arm.tool_axis()[2])))


def side_points(side: str) -> dict[str, tuple[float, float]]:
    """Every task point the arm on ``side`` must reach (x, y), table frame."""
    pts = {f"disc y={y}": (-0.6, y) for y in (0.2787, 0.418, 0.5573)}
    pts |= {f"target y={y}": (0.6, y) for y in (0.0836, 0.2508, 0.418, 0.5852, 0.7524)}
    cy = 0.15 if side == "A" else 0.686  # own resting region: corners, edge midpoints, centre
    pts |= {f"rest ({x}, {y:.3f})": (x, y) for x in (0.1, 0.3, 0.5) for y in (cy - 0.1, cy, cy + 0.1)}
    for cx, cy in ((0.33, 0.53), (0.33, 0.14)):  # both pass clusters, centre and spread
        for dx, dy in ((0, 0), (0.06, 0), (-0.06, 0), (0, 0.06), (0, -0.06)):
            pts[f"pass ({cx + dx:.2f}, {cy + dy:.2f})"] = (cx + dx, cy + dy)
    return pts


# -- model ------------------------------------------------------------------------------


def test_model_has_six_hinges_with_ur5e_limits() -> None:
    m = mujoco.MjModel.from_xml_path(str(MODEL_PATH))
    assert m.njnt == 6 and m.nu == 6
    assert [m.joint(i).name for i in range(6)] == JOINTS
    assert all(t == mujoco.mjtJoint.mjJNT_HINGE for t in m.jnt_type)
    assert all(m.jnt_limited)
    np.testing.assert_allclose(m.jnt_range, [[-lim, lim] for lim in LIMITS], atol=1e-6)
    np.testing.assert_allclose(m.actuator_forcerange, [[-150, 150]] * 3 + [[-28, 28]] * 3)
    assert 15.0 < sum(m.body_mass) < 20.0  # UR5e's links weigh about 17.6 kg together


def test_period_sets_the_physics_timestep() -> None:
    assert SimArm(period_s=0.002).model.opt.timestep == 0.002
    with pytest.raises(ValueError):
        SimArm(period_s=0.05)


@pytest.mark.parametrize("side", ["A", "B"])
def test_mjcf_forward_kinematics_matches_ur5e_dh(side: str) -> None:
    arm = SimArm(side)
    m, d = arm.model, mujoco.MjData(arm.model)
    rng = np.random.default_rng(7)
    configs = [np.zeros(6), np.array([0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0])]
    configs += [rng.uniform(-np.array(LIMITS), np.array(LIMITS)) for _ in range(20)]
    for q in configs:
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        want = dh_flange(q, arm.base_pose)
        np.testing.assert_allclose(d.site("flange").xpos, want[:3, 3], atol=1e-9)
        np.testing.assert_allclose(d.site("flange").xmat.reshape(3, 3), want[:3, :3], atol=1e-9)
        # The tool point is tool_length further along the flange's z axis.
        np.testing.assert_allclose(d.site("tcp").xpos, want[:3, 3] + arm.tool_length * want[:3, 2], atol=1e-9)


def test_side_b_mirrors_side_a() -> None:
    xa, ya, yawa = default_base_pose("A")
    xb, yb, yawb = default_base_pose("B")
    assert (xb, yb, yawb) == pytest.approx((xa, 0.836 - ya, -yawa))
    assert mirror(REST_A) == pytest.approx((0.3, 0.686, 0.02))


# -- interface ----------------------------------------------------------------------------


@pytest.mark.parametrize("side", ["A", "B"])
def test_starts_at_rest_with_tool_down(side: str) -> None:
    arm = SimArm(side)
    assert isinstance(arm, Driver)
    assert arm.actual() == pytest.approx(REST_A if side == "A" else mirror(REST_A), abs=1e-9)
    assert tilt_deg(arm) < 1e-6
    # Held there: a period of commands to the same point does not move it.
    arm.start()
    for _ in range(200):
        arm.command(arm.actual(), ZERO, ZERO)
    assert arm.actual() == pytest.approx(REST_A if side == "A" else mirror(REST_A), abs=1e-6)


def test_command_needs_start_and_stop_is_idempotent() -> None:
    arm = SimArm()
    with pytest.raises(DriverError):
        arm.command(REST_A, ZERO, ZERO)
    arm.start()
    arm.command(REST_A, ZERO, ZERO)
    arm.stop()
    arm.stop()
    with pytest.raises(DriverError):
        arm.command(REST_A, ZERO, ZERO)


@pytest.mark.parametrize(
    "p, v, a",
    [
        ((math.nan, 0.2, 0.02), ZERO, ZERO),
        ((0.3, math.inf, 0.02), ZERO, ZERO),
        ((0.3, 0.2, 0.02), (0.0, math.nan, 0.0), ZERO),
        ((0.3, 0.2, 0.02), ZERO, (0.0, 0.0, -math.inf)),
        ((0.3, 0.2), ZERO, ZERO),
        ("abc", ZERO, ZERO),
    ],
)
def test_bad_command_is_refused_without_changing_state(p, v, a) -> None:
    arm = SimArm()
    arm.start()
    for q in min_jerk(REST_A, (0.2, 0.3, 0.05), 0.2, arm.period_s):  # be mid-motion
        arm.command(q, ZERO, ZERO)
    before = (arm.q, arm.data.qvel.copy(), arm.q_ref, arm.data.ctrl.copy(), arm.time_s, arm.actual())
    with pytest.raises(ValueError):
        arm.command(p, v, a)
    after = (arm.q, arm.data.qvel.copy(), arm.q_ref, arm.data.ctrl.copy(), arm.time_s, arm.actual())
    for x, y in zip(before, after):
        np.testing.assert_array_equal(x, y)
    # ...and the next good command still works from there.
    arm.command((0.2, 0.3, 0.05), ZERO, ZERO)
    assert arm.time_s > before[4]


def test_check_vec3() -> None:
    assert check_vec3("p", np.array([1, 2, 3])) == (1.0, 2.0, 3.0)
    for bad in [(1, 2), (1, 2, 3, 4), (1, None, 3), (1, 2, math.nan), None]:
        with pytest.raises(ValueError):
            check_vec3("p", bad)


# -- tracking -----------------------------------------------------------------------------


# Rest -> disc -> far target, minimum-jerk legs.  The rest -> disc leg goes round the
# far side of the base through a via point: the straight line passes within 4 cm of
# the base axis, which a tool-down UR5e cannot follow (test_crossing_the_keep_out_...).
# Leg times are the shortest at which no joint reaches its speed or acceleration limit
# (peak 2.7 rad/s on the pan joint), so the error below is the servo's, not the limits'.
TOUR_A = [REST_A, (-0.05, 0.62, 0.08), (-0.6, 0.5, 0.02), (0.6, 0.7524, 0.02)]
TOUR_S = [1.5, 1.5, 2.4]


@pytest.mark.parametrize(
    "side, period_s, p99_mm, max_mm", [("A", 0.001, 0.5, 0.5), ("B", 0.001, 0.5, 0.5), ("A", 0.004, 1.0, 1.0)]
)
def test_tracks_a_smooth_rest_disc_target_tour(side: str, period_s: float, p99_mm: float, max_mm: float) -> None:
    # Measured at 1 ms: p50 0.11, p99 0.17, max 0.17 mm; at 4 ms: 0.23 / 0.33 / 0.33 mm
    # (the PD servo's lag behind its reference under acceleration: M qdd / kp).  The
    # bounds leave ~3x margin and still fail for a one-period delay at 1 m/s (1 mm).
    arm = SimArm(side, period_s=period_s)
    arm.start()
    tour = TOUR_A if side == "A" else [mirror(p) for p in TOUR_A]
    errors, peak_rate, worst_tilt = [], 0.0, 0.0
    for (a, b), duration in zip(zip(tour, tour[1:]), TOUR_S):
        for p in min_jerk(a, b, duration, period_s):
            q_before = arm.q_ref
            arm.command(p, ZERO, ZERO)
            errors.append(math.dist(arm.actual(), p))
            peak_rate = max(peak_rate, float(np.max(np.abs(arm.q_ref - q_before))) / period_s)
            worst_tilt = max(worst_tilt, tilt_deg(arm))
    errors_mm = np.array(errors) * 1e3
    assert peak_rate < 0.95 * math.pi  # the limits never engaged
    assert np.percentile(errors_mm, 99) < p99_mm
    assert errors_mm.max() < max_mm
    assert worst_tilt < 0.5


@pytest.mark.parametrize("side", ["A", "B"])
def test_crossing_the_keep_out_lags_but_stays_safe_and_recovers(side: str) -> None:
    # Straight rest -> disc in 1 s passes ~4 cm from the base axis: the arm has to swing
    # round it at its joint-speed limit.  It lags (measured up to 0.64 m), but keeps the
    # tool down, respects the speed limit and arrives soon after the setpoint stops.
    arm = SimArm(side)
    arm.start()
    disc = (-0.6, 0.418, 0.02)
    worst_tilt, worst_rate = 0.0, 0.0
    path = min_jerk(arm.actual(), disc, 1.0, arm.period_s) + [disc] * 1500
    for p in path:
        q_before = arm.q_ref
        arm.command(p, ZERO, ZERO)
        worst_tilt = max(worst_tilt, tilt_deg(arm))
        worst_rate = max(worst_rate, float(np.max(np.abs(arm.q_ref - q_before) / arm.period_s / JOINT_SPEED_LIMIT)))
        assert float(np.max(np.abs(arm.data.qvel) / JOINT_SPEED_LIMIT)) < 1.05  # the physical joints too
    assert worst_rate <= 1.0 + 1e-9
    assert worst_tilt < 1.0  # measured 0.15 deg
    assert math.dist(arm.actual(), disc) < 0.005  # measured: within 5 mm 0.8 s (A) / 0.5 s (B) after the end


# -- reach --------------------------------------------------------------------------------


@pytest.mark.parametrize("side", ["A", "B"])
def test_every_task_point_is_reachable_tool_down(side: str) -> None:
    failures = []
    for name, (x, y) in side_points(side).items():
        for z in (0.0, 0.15):
            target = (x, y, z)
            arm = SimArm(side)
            arm.start()
            for p in min_jerk(arm.actual(), target, 1.5, arm.period_s) + [target] * 1000:
                arm.command(p, ZERO, ZERO)
            err = math.dist(arm.actual(), target)
            if err > 0.005 or tilt_deg(arm) > 0.5:
                failures.append(f"{name} z={z}: error {err * 1e3:.1f} mm, tilt {tilt_deg(arm):.2f} deg")
    assert not failures, failures


# -- limits -------------------------------------------------------------------------------


def _assert_within_limits(arm: SimArm) -> None:
    lo, hi = arm.model.jnt_range.T
    assert np.all(arm.q > lo) and np.all(arm.q < hi), arm.q
    assert np.all(arm.q_ref > lo) and np.all(arm.q_ref < hi), arm.q_ref


def test_unreachable_setpoints_keep_joints_within_limits() -> None:
    arm = SimArm()
    arm.start()
    bx, by, _ = arm.base_pose
    unreachable = [
        (3.0, 3.0, 3.0),
        (-5.0, -5.0, -1.0),
        (bx, by, 0.05),
        (bx + 0.05, by, 0.0),
        (0.8, 0.83, 0.0),
        (bx, by, 2.0),
    ]
    for target in unreachable:
        for _ in range(1500):
            arm.command(target, ZERO, ZERO)
            _assert_within_limits(arm)
        assert np.all(np.isfinite(arm.q))
        assert tilt_deg(arm) < 0.5  # best effort keeps the tool down
    # Never into the table: the setpoint is clamped to z >= 0.
    for _ in range(1500):
        arm.command((0.3, 0.2, -0.5), ZERO, ZERO)
    assert arm.actual()[2] > -1e-3
    # Best effort out of reach: stretched toward the setpoint, tool point on its bearing.
    for _ in range(2000):
        arm.command((0.825, 0.836, 0.0), ZERO, ZERO)
    x, y, _ = arm.actual()
    reach = math.hypot(x - bx, y - by)
    assert 0.89 < reach < math.hypot(0.825 - bx, 0.836 - by)
    bearing = math.atan2(0.836 - by, 0.825 - bx)
    assert abs(math.remainder(math.atan2(y - by, x - bx) - bearing, 2 * math.pi)) < 0.01


def test_circling_the_base_winds_pan_to_its_limit_and_unwinds() -> None:
    # Four laps round the base would turn the pan 8 pi; its range is +-2 pi, so the arm
    # must unwind once on the way, braking before the limit (physical joint included).
    arm = SimArm()
    arm.start()
    bx, by, _ = arm.base_pose
    radius, lap_s = 0.25, 3.0
    for _ in range(1500):
        arm.command((bx + radius, by, 0.05), ZERO, ZERO)
    pan_seen = []
    for k in range(round(4 * lap_s / arm.period_s)):
        th = 2 * math.pi * k * arm.period_s / lap_s
        arm.command((bx + radius * math.cos(th), by + radius * math.sin(th), 0.05), ZERO, ZERO)
        _assert_within_limits(arm)
        pan_seen.append(arm.q[0])
    peak = int(np.argmax(np.array(pan_seen) > 2 * math.pi - 0.05))
    assert peak > 0  # wound up to the limit...
    assert min(pan_seen[peak:]) < pan_seen[peak] - math.pi  # ...and unwound from it
