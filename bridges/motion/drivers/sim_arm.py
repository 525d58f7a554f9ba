"""A simulated 6-DoF arm (UR5e kinematics, MuJoCo) behind the ``Driver`` interface.

Each ``command`` is one control period:

1. Setpoint -> joint goal: closed-form inverse kinematics of the UR5e with the tool
   pointing straight down, in one fixed branch (shoulder reaching out, elbow up, wrist
   2 outward, the posture UR arms pick from), with wrist 3 (tool yaw) held.  A setpoint
   the arm cannot reach tool-down is moved to the nearest one it can (see "Best
   effort" below).  Closed form rather than iterated damped least squares because the
   agent's hand often passes close to the base: there the iterated solver folds the
   arm and stays stuck (our first, DLS version ended 0.3-0.5 m off on rest -> disc); the
   closed form has no such trap and costs a few microseconds.
2. Joint reference: ``q_ref`` follows the goal within the joint speed and
   acceleration limits, braking before the joint limits; each limit scales all joints
   together, so the reference stays tool-down while limited.
3. Servo and physics: a PD joint loop (MuJoCo ``general`` actuators, torque limited,
   gravity compensated) tracks ``q_ref`` with a velocity feed-forward from the change
   of ``q_ref``; ``mj_step`` advances the physics by ``period_s`` (the model timestep).

``actual`` reports the simulated tool-point site after the physics, so it shows the
servo's lag and the arm's speed and reach limits, not the IK's wish.

Best effort: a setpoint is first clamped to the workspace box (the table, z in
[0, 0.3] m: the tool never goes into the table).  With the tool vertical, the tool point
cannot come closer than ``D4`` (0.1333 m, the shoulder-to-wrist offset) to the base's
vertical axis; setpoints inside ``KEEP_OUT_RADIUS`` of it are pushed out radially.
Beyond the reach the arm stretches toward the setpoint (elbow kept 0.15 rad short of
straight, away from the singularity).  Frame throughout: the table frame (``base``),
which is also the MuJoCo world frame.  Model and figures: sim_arm.xml, docs/drivers.md.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Literal

import mujoco
import numpy as np

from bridges.motion.drivers.base import DriverError, JointLimits, Vec3, check_vec3
from bridges.motion.drivers.mjarm import MujocoJointArm
from papac_net.model.keepout import KeepOut

MODEL_PATH = Path(__file__).with_name("sim_arm.xml")

# UR5e standard-DH parameters (m).  sim_arm.xml encodes the same table; the tests
# check that the two agree.
D1, A2, A3, D4, D5, D6 = 0.1625, -0.425, -0.3922, 0.1333, 0.0997, 0.0996

TABLE_LENGTH = 1.65
TABLE_WIDTH = 0.836
"""Table size (m).  Side B's edge is at y = TABLE_WIDTH; side B mirrors side A in y."""
WORKSPACE = ((-TABLE_LENGTH / 2, TABLE_LENGTH / 2), (0.0, TABLE_WIDTH), (0.0, 0.3))
"""Box (m, table frame) setpoints are clamped to: over the table, never into it."""

BASE_POSE_A: tuple[float, float, float] = (-0.14, 0.26, -math.pi / 2)
"""Default mount of the base on side A: x (m), y (m), yaw (rad), table frame.

Left of the resting region, so the elbow never folds past 166 deg to reach into it,
and close enough to the far target (0.6, 0.7524) for the elbow to stay 23 deg from
straight there.  The yaw makes the arm face into the table (+y) at shoulder_pan = 0.
docs/drivers.md has the reach figures.
"""
REST_A: Vec3 = (0.3, 0.15, 0.02)
"""Where the tool point starts on side A (m, table frame): the resting region's centre."""
TOOL_LENGTH = 0.10
"""Default tool point distance beyond the flange along the tool axis (m)."""
JOINT_SPEED_LIMIT = np.full(6, math.pi)
"""Joint-speed limits (rad/s), UR5e: 180 deg/s on every joint."""
JOINT_ACCEL_LIMIT = np.array([30.0, 15.0, 25.0, 40.0, 40.0, 40.0])
"""Joint-acceleration limits (rad/s^2) of the joint reference.

Shoulder pan: about 80% of what its 150 N m give on the largest pan inertia over the
task's points (4.0 kg m^2 with the tool at the far target, 0.5-2.3 kg m^2 elsewhere: M(q)
from the model); it is the joint that binds on the way round the base.  The others:
about half of what the torque limits give with the arm stretched (150 N m on ~3.5 kg m^2
for the lift, 28 N m on ~0.15 kg m^2 for the wrists); a faster lift and elbow bow the
joint-space path off the table (docs/safety.md).  So the physical arm can follow the
reference: it never has to catch up faster than the speed limit.
"""
JOINT_JERK_LIMIT = np.array([600.0, 600.0, 1000.0, 1600.0, 1600.0, 1600.0])
"""Joint-jerk limits (rad/s^3) of the bridge's joint-space stops: design (UR publishes none),
each joint's acceleration limit reached in 25 ms (the pan's in 50 ms)."""
NORMAL_SHARE = 0.8
"""The bridge's normal joint acceleration and jerk limits are this share of the braking ones
(the data-sheet figures above), so that a stop can always be harder than the motion it ends."""
KEEP_OUT_RADIUS = 0.15
"""Setpoints closer than this (m) to the base's vertical axis are pushed out to it.

D4 = 0.1333 m is the hard limit for a vertical tool; the margin keeps the pan joint's
rate finite at the boundary (it grows like 1 / sqrt(r^2 - D4^2)).
"""
KEEP_OUT_REPORTED = KEEP_OUT_RADIUS + 0.02
"""Radius (m) of the keep-out the driver reports for the agent to steer round (``keep_out``).

The keep-out cylinder plus 2 cm, so that a hand steered to its edge gets no setpoints
pushed out; the agent adds its own margin for turning (KeepOutParams, docs/model.md).
"""
ELBOW_MIN = 0.15
"""Smallest elbow bend (rad) the IK asks for, so a far setpoint never straightens the arm."""

_LIMIT_MARGIN = 2e-3  # rad: q_ref stays this far inside the joint limits, so the servo never presses on them
# (braking at the pan's acceleration limit, the physical joint runs up to 1.1 mrad past its reference)
_L2, _L3 = -A2, -A3  # link lengths of the planar shoulder-elbow-wrist chain
_D_MAX = math.sqrt(_L2**2 + _L3**2 + 2 * _L2 * _L3 * math.cos(ELBOW_MIN))
_D_MIN = math.sqrt(_L2**2 + _L3**2 + 2 * _L2 * _L3 * math.cos(math.pi - ELBOW_MIN))
_R_KEEP_OUT = math.sqrt(KEEP_OUT_RADIUS**2 - D4**2)
_TWO_PI = 2.0 * math.pi


def mirror(point: Sequence[float]) -> Vec3:
    """The side-B counterpart of a side-A point (m, table frame): y -> TABLE_WIDTH - y."""
    x, y, z = check_vec3("point", point)
    return (x, TABLE_WIDTH - y, z)


def default_base_pose(side: Literal["A", "B"]) -> tuple[float, float, float]:
    """Default (x m, y m, yaw rad) of the base for ``side``; B mirrors A."""
    x, y, yaw = BASE_POSE_A
    if side == "A":
        return (x, y, yaw)
    if side == "B":
        return (x, TABLE_WIDTH - y, -yaw)
    raise ValueError(f"side: expected 'A' or 'B', got {side!r}")


def ur5e_joint_limits(lower: Sequence[float], upper: Sequence[float], tool_length: float) -> JointLimits:
    """The UR5e's joint limits for the bridge's joint-space smoothing (rad, rad/s, rad/s^2, rad/s^3).

    Speed: UR5e data sheet, 180 deg/s every joint.  Braking acceleration: about half what
    the torque limits give each joint with the arm stretched (``JOINT_ACCEL_LIMIT``);
    braking jerk: ``JOINT_JERK_LIMIT``; normal limits ``NORMAL_SHARE`` of those.  Reach
    (m, per joint, a bound on the distance from its axis to the tool point): the link
    lengths beyond the joint summed.
    """
    beyond = [abs(A2) + abs(A3) + D4 + D5 + D6, abs(A2) + abs(A3) + D4 + D5 + D6, abs(A3) + D4 + D5 + D6, D4 + D5 + D6]
    reach = [r + tool_length for r in beyond] + [D5 + D6 + tool_length, 0.01]  # wrist 3: the tool is on its axis
    return JointLimits(
        lower=tuple(float(x) + _LIMIT_MARGIN for x in lower),
        upper=tuple(float(x) - _LIMIT_MARGIN for x in upper),
        max_velocity=tuple(JOINT_SPEED_LIMIT.tolist()),
        max_acceleration=tuple((NORMAL_SHARE * JOINT_ACCEL_LIMIT).tolist()),
        max_jerk=tuple((NORMAL_SHARE * JOINT_JERK_LIMIT).tolist()),
        brake_acceleration=tuple(JOINT_ACCEL_LIMIT.tolist()),
        brake_jerk=tuple(JOINT_JERK_LIMIT.tolist()),
        reach=tuple(reach),
    )


class TableArm(MujocoJointArm):
    """A simulated arm on the table, following Cartesian tool-point setpoints
    (``command``) or the bridge's joint trajectory (``command_joints``, the joint-space
    capability of ``JointDriver``).  A subclass is one arm: its model, data-sheet
    limits, mount and keep-out (the class attributes and hooks below) and its
    closed-form tool-down IK (``_goal``).

    ``side``: which edge the arm is mounted at ("A" or "B"); sets the default base pose
    and start point (side B mirrors side A).  ``period_s``: control period and physics
    timestep (s); the servo gains are tuned for 0.5-4 ms.  ``base_pose``: (x m, y m,
    yaw rad) of the base in the table frame, overriding the side's default.
    ``tool_length``: tool point beyond the flange along the tool axis (m).  ``start``:
    initial tool point (m, table frame), default the side's resting-region centre; the
    arm is put there at construction, at rest, tool pointing down.
    """

    def __init__(
        self,
        side: Literal["A", "B"] = "A",
        *,
        period_s: float = 0.001,
        base_pose: tuple[float, float, float] | None = None,
        tool_length: float = TOOL_LENGTH,
        start: Sequence[float] | None = None,
    ) -> None:
        if side not in ("A", "B"):
            raise ValueError(f"side: expected 'A' or 'B', got {side!r}")
        if not 0.0 < period_s <= 0.004:
            raise ValueError(
                f"period_s: expected 0 < period_s <= 0.004 s (servo gains are tuned for that), got {period_s}"
            )
        if not 0.0 <= tool_length <= 0.3:
            raise ValueError(f"tool_length: expected 0..0.3 m, got {tool_length}")
        bx, by, yaw = self._default_base_pose(side) if base_pose is None else check_vec3("base_pose", base_pose)
        self.side = side
        self.name = f"{self.name_prefix}:{side}"
        self.period_s = float(period_s)
        self.base_pose = (bx, by, yaw)
        self.tool_length = float(tool_length)
        self.keep_out = self._keep_out_zone(bx, by, yaw)

        m = mujoco.MjModel.from_xml_path(str(self.model_path))
        m.opt.timestep = self.period_s
        base = m.body("base").id
        m.body_pos[base] = (bx, by, 0.0)
        m.body_quat[base] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
        self._tcp = m.site("tcp").id
        m.site_pos[self._tcp] = m.site_pos[m.site("flange").id] + (0.0, 0.0, tool_length)
        self.model = m
        self.data = mujoco.MjData(m)

        self._cos, self._sin = math.cos(yaw), math.sin(yaw)
        self._wrist_up = self._wrist_height(tool_length)
        # Per-joint constants as plain float lists (see _follow).
        self._lo = (m.jnt_range[:, 0] + _LIMIT_MARGIN).tolist()
        self._hi = (m.jnt_range[:, 1] - _LIMIT_MARGIN).tolist()
        speed, accel = self.joint_speed_limit, self.joint_accel_limit
        self._v_max = speed.tolist()
        self._dv_max = (accel * self.period_s).tolist()
        self._brake_k = np.sqrt(2.0 * accel).tolist()
        self._deadbeat_gap = (2.0 * accel * self.period_s**2).tolist()
        # ctrl = q_ref + (kv / kp) qdot_ref turns the PD loop kp (ctrl - q) - kv qdot into
        # kp (q_ref - q) + kv (qdot_ref - qdot): a velocity feed-forward with one actuator.
        self._ff = (-m.actuator_biasprm[:, 2] / m.actuator_gainprm[:, 0]).tolist()

        if start is None:
            start = REST_A if side == "A" else mirror(REST_A)
        self._q_ref = self._goal(check_vec3("start", start), [0.0] * m.njnt)
        self._v_ref = [0.0] * m.njnt
        self._goal_prev = self._q_ref
        d = self.data
        d.qpos[:] = self._q_ref
        d.ctrl[:] = self._q_ref
        mujoco.mj_forward(m, d)
        self._running = False
        self.joint_limits = self._limits(m.jnt_range[:, 0], m.jnt_range[:, 1], self.tool_length)
        self._init_joint_space()

    # -- what each arm supplies -----------------------------------------------------

    arm: str  # its name (``make``'s option ``arm``)
    name_prefix: str  # the driver's name, before ":side"
    model_path: Path  # its MJCF
    joint_speed_limit: np.ndarray  # rad/s per joint, the data sheet's
    joint_accel_limit: np.ndarray  # rad/s^2 per joint, what the joint reference may ask

    def _default_base_pose(self, side: str) -> tuple[float, float, float]:
        raise NotImplementedError

    def _keep_out_zone(self, bx: float, by: float, yaw: float) -> KeepOut:
        raise NotImplementedError

    def _wrist_height(self, tool_length: float) -> float:
        """Height (m) of the IK's wrist point over the tool point's, less any fixed offset."""
        raise NotImplementedError

    def _limits(self, lower: Sequence[float], upper: Sequence[float], tool_length: float) -> JointLimits:
        raise NotImplementedError

    def _goal(self, target: Sequence[float], near: list[float]) -> list[float]:
        """Joint positions (rad) putting the tool point at ``target`` (table frame), tool down, nearest ``near``."""
        raise NotImplementedError

    # -- Driver interface -----------------------------------------------------------

    def start(self) -> None:
        """Make the arm follow commands (no-op if already started).  It holds its pose until then."""
        self._running = True

    def command(self, p: Sequence[float], v: Sequence[float], a: Sequence[float]) -> None:
        """One control period: move the joint reference toward ``p``, then step the physics.

        ``p`` (m), ``v`` (m/s), ``a`` (m/s^2): table frame.  ``v`` and ``a`` are checked
        but not used: the servo's feed-forward comes from the joint reference itself,
        which stays consistent with the speed and joint limits where ``v`` would not.
        ``ValueError`` (state untouched) for a malformed or non-finite setpoint;
        ``DriverError`` if not started.
        """
        target = check_vec3("p", p)
        check_vec3("v", v)
        check_vec3("a", a)
        if not self._running:
            raise DriverError(f"{self.name}: command before start() or after stop()")
        goal = self._goal(target, self._goal_prev)
        q_new, v = self._follow(goal)
        self._q_ref, self._v_ref, self._goal_prev = q_new, v, goal
        self.data.ctrl[:] = [q + k * w for q, k, w in zip(q_new, self._ff, v)]
        mujoco.mj_step(self.model, self.data)

    def actual(self) -> Vec3:
        """Simulated tool-point position (m, table frame) after the last physics step."""
        x = self.data.site_xpos[self._tcp]
        return (float(x[0]), float(x[1]), float(x[2]))

    def stop(self) -> None:
        """Stop following commands; the servo keeps holding the last reference.  Idempotent."""
        self._running = False

    # -- joint-space capability (JointDriver) -----------------------------------------

    def ik(self, p: Sequence[float], near_q: Sequence[float]) -> tuple[float, ...]:
        """Closed-form tool-down IK (``_goal``): joints (rad) for tool point ``p`` (m), nearest ``near_q``."""
        return tuple(self._goal(check_vec3("p", p), [float(x) for x in near_q]))

    def _joint_commanded(self, q: list[float], qd: list[float]) -> None:
        # A Cartesian command after joint commands continues from where the joints are.
        self._q_ref, self._v_ref, self._goal_prev = q, qd, q

    # -- simulation extras (not part of the Driver interface) -------------------------

    @property
    def q(self) -> np.ndarray:
        """Simulated joint positions (rad), in the model's joint order."""
        return self.data.qpos.copy()

    @property
    def q_ref(self) -> np.ndarray:
        """Joint reference (rad) the servo tracks."""
        return np.array(self._q_ref)

    @property
    def time_s(self) -> float:
        """Simulated time (s) since construction."""
        return float(self.data.time)

    def tool_axis(self) -> np.ndarray:
        """Unit tool axis (table frame) of the simulated arm; (0, 0, -1) is pointing down."""
        return self.data.site_xmat[self._tcp].reshape(3, 3)[:, 2].copy()

    # -- the joint reference --------------------------------------------------------

    def _follow(self, goal: list[float]) -> tuple[list[float], list[float]]:
        """Next joint reference (rad) and its velocity (rad/s), one period toward ``goal``.

        Moves with the goal's own velocity plus a correction that closes the gap left
        behind it in one step when small and at the braking rate sqrt(2 a gap) when
        large (arriving without overshoot).  Every limit scales the whole joint velocity,
        never one joint: tool-down is linear in q for both arms (UR5e q2 + q3 + q4 = q5 =
        -pi/2; Panda q3 = q5 = 0, q6 = q2 - q4), so a reference that moves along a
        joint-space line between tool-down goals keeps the tool down.  Plain floats:
        numpy's per-call overhead dominates on six or seven numbers.
        """
        dt = self.period_s
        q_old, v_old, goal_prev = self._q_ref, self._v_ref, self._goal_prev
        gap = [g - q for g, q in zip(goal_prev, q_old)]  # = goal - q_old - v_goal dt
        gain = 1.0 / dt
        for e, k, dead in zip(gap, self._brake_k, self._deadbeat_gap):
            if abs(e) > dead:  # here sqrt(2 a gap) < gap / dt
                gain = min(gain, k / math.sqrt(abs(e)))
        v = [(g - gp) / dt + gain * e for g, gp, e in zip(goal, goal_prev, gap)]

        over = max(abs(w - w0) / dv for w, w0, dv in zip(v, v_old, self._dv_max))
        if over > 1.0:
            v = [w0 + (w - w0) / over for w, w0 in zip(v, v_old)]
        over = max(abs(w) / vmax for w, vmax in zip(v, self._v_max))
        # Never faster toward a joint limit than lets the joint stop in the room left.
        for w, q, lo, hi, k in zip(v, q_old, self._lo, self._hi, self._brake_k):
            room = hi - q if w > 0.0 else q - lo
            over = max(over, abs(w) / (k * math.sqrt(max(room, 0.0)) + 1e-12))
        if over > 1.0:
            v = [w / over for w in v]

        q_new = [min(max(q + w * dt, lo), hi) for q, w, lo, hi in zip(q_old, v, self._lo, self._hi)]
        return q_new, [(qn - q) / dt for qn, q in zip(q_new, q_old)]


class SimArm(TableArm):
    """Simulated UR5e-like arm on the table; parameters as ``TableArm``."""

    arm = "ur5e"
    name_prefix = "sim_arm"
    model_path = MODEL_PATH
    joint_speed_limit = JOINT_SPEED_LIMIT
    joint_accel_limit = JOINT_ACCEL_LIMIT

    def _default_base_pose(self, side: str) -> tuple[float, float, float]:
        return default_base_pose(side)  # type: ignore[arg-type]

    def _keep_out_zone(self, bx: float, by: float, yaw: float) -> KeepOut:
        # Go round the base on the table side: the tail points along the base frame's x
        # axis, away from where the arm reaches (it reaches along -x), toward its edge.
        return KeepOut(bx, by, KEEP_OUT_REPORTED, math.cos(yaw), math.sin(yaw))

    def _wrist_height(self, tool_length: float) -> float:
        return tool_length + D6  # wrist 3's centre sits this far above the tool point

    def _limits(self, lower: Sequence[float], upper: Sequence[float], tool_length: float) -> JointLimits:
        return ur5e_joint_limits(lower, upper, tool_length)

    def _goal(self, target: Vec3, near: list[float]) -> list[float]:
        """Joint positions putting the tool point at ``target`` (table frame), tool down.

        Geometry (base frame): with the tool vertical, joints 2-4 are parallel and level,
        so wrist 3's centre lies D4 to the side of the vertical plane through the base
        axis that holds the shoulder, elbow and wrist 1, and D5 beyond wrist 1 in that
        plane.  Pan puts the plane there; a planar two-link solve places wrist 1; wrist 1
        levels wrist 2's axis; wrist 2 at -pi/2 turns the tool down.  Where angles wrap,
        the turn nearest ``near`` (the previous goal, so goals are continuous), within
        the joint limits.
        """
        (xlo, xhi), (ylo, yhi), (zlo, zhi) = WORKSPACE
        x = min(max(target[0], xlo), xhi) - self.base_pose[0]
        y = min(max(target[1], ylo), yhi) - self.base_pose[1]
        z = min(max(target[2], zlo), zhi)
        c, s = self._cos, self._sin
        xb, yb = c * x + s * y, c * y - s * x  # into the base frame (yaw only)
        zw = z + self._wrist_up

        rho = math.hypot(xb, yb)
        if rho < KEEP_OUT_RADIUS:
            # Push out radially; straight over the axis, keep the current bearing.
            bearing = math.atan2(yb, xb) if rho > 1e-9 else near[0] - math.atan2(D4, -_R_KEEP_OUT)
            xb, yb, rho = KEEP_OUT_RADIUS * math.cos(bearing), KEEP_OUT_RADIUS * math.sin(bearing), KEEP_OUT_RADIUS
        r_wrist = -math.sqrt(rho * rho - D4 * D4)  # in-plane position of wrist 3; UR arms reach along -x

        # Planar chain to wrist 1, which is D5 nearer the base axis than wrist 3.
        px, py = -(r_wrist + D5), D1 - zw
        dist = math.hypot(px, py)
        if not _D_MIN <= dist <= _D_MAX:  # beyond reach (or folded tighter than the elbow's limit)
            k = min(max(dist, _D_MIN), _D_MAX) / max(dist, 1e-12)
            px, py, dist = px * k, py * k, dist * k
            r_wrist = -px - D5
        q1 = math.atan2(yb, xb) + math.atan2(D4, r_wrist)  # the tool point on the setpoint's bearing
        c3 = (dist * dist - _L2 * _L2 - _L3 * _L3) / (2.0 * _L2 * _L3)
        q3 = math.acos(min(max(c3, -1.0), 1.0))  # elbow up
        q2 = math.atan2(py, px) - math.atan2(_L3 * math.sin(q3), _L2 + _L3 * math.cos(q3))
        q4 = -math.pi / 2 - q2 - q3
        goal = [q1, q2, q3, q4, -math.pi / 2, near[5]]

        lo, hi = self._lo, self._hi
        for i in (0, 1, 3):  # joints whose +-2 pi range holds two turns
            g = near[i] + math.remainder(goal[i] - near[i], _TWO_PI)
            if g > hi[i]:
                g -= _TWO_PI
            elif g < lo[i]:
                g += _TWO_PI
            goal[i] = g
        return goal


ARMS = ("ur5e", "panda")
"""The simulated arms ``make`` builds (option ``arm``)."""


def make(side: str, start: tuple[float, float, float], period_s: float, options: dict[str, str]):
    """The ``papac.drivers`` plug-in ``sim-arm``; option ``arm`` names the simulated arm (``ARMS``; default ur5e)."""
    unknown = set(options) - {"arm"}
    if unknown:
        raise ValueError(f"the sim-arm driver takes only arm={'|'.join(ARMS)}, got {sorted(unknown)}")
    arm = options.get("arm", "ur5e")
    if arm == "ur5e":
        return SimArm(side=side, period_s=period_s, start=start)
    if arm == "panda":
        from bridges.motion.drivers.sim_panda import SimPanda  # imports this module

        return SimPanda(side=side, period_s=period_s, start=start)
    raise ValueError(f"arm: expected one of {', '.join(ARMS)}, got {arm!r}")
