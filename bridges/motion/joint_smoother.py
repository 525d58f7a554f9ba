"""Jerk-limited smoothing in an arm's joint space, with the tool point's Cartesian view.

For a driver with the joint-space capability (``JointDriver``: joint limits, ``ik``,
``fk``, ``command_joints``), the bridge smooths where the limits live:
each Cartesian setpoint goes through the driver's IK to a joint target, ruckig plans all
joints together within the arm's joint velocity, acceleration and jerk limits, and the
tool point and its velocity come from forward kinematics of the commanded joints.  So
the command is one the arm can follow by construction, and what the bridge publishes and
monitors (``state``) is where the commanded arm puts its tool point.

``JointSmoother`` has the public interface of :class:`bridges.motion.smoother.Smoother`
(``state``, ``mode``, ``step``, ``brake``, ``stopping``, the error counters), so the
bridge core runs either one unchanged; ``joint_state`` is the joint command.

Units: joints rad, rad/s, rad/s^2, rad/s^3; the Cartesian view m, m/s, m/s^2 in the
table frame.  Modes as in ``Smoother`` (TRACK, SHED, BRAKE, FALLBACK), per joint.

Stopping estimate (T_s, B_s) for the separation monitor: ruckig's offline stop of every
joint at the braking limits (velocity interface, phase-synchronised: exactly what
``brake()`` then does online), T_s its duration, and B_s the farthest the tool point gets
from where it is: the largest FK distance over ``STOP_SAMPLES`` samples of the braking
trajectory plus a bound on the deviation between samples.  Between two samples delta
apart the tool point lies within delta^2/8 max|p''| of the chord joining them, and every
chord point is no farther from the start than the farther end, so

    B_s <= max_k |fk(q(t_k)) - p0| + delta^2 / 8 * A,
    A    = sum_i R_i |qdd_i|max + 3 (sum_i R_i |qd_i|max) (sum_i |qd_i|max)

with R_i the joint's reach bound (``JointLimits.reach``): for a serial chain of revolute
joints the tool velocity is sum_i w_i x r_i qd_i with |r_i| <= R_i, and differentiating
that once more gives the bound A on |p''| (docs/safety.md has the derivation).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence

from ruckig import ControlInterface, InputParameter, OutputParameter, Ruckig, Synchronization, Trajectory

from bridges.motion.drivers.base import JointDriver, JointLimits
from bridges.motion.joint_path import JointPath
from bridges.motion.smoother import MIN_V_SCALE, MotionState, SmootherMode, StopEstimate, _fallback_brake_axis
from bridges.motion.stopping import stop_from_speed, stoppable_speed
from bridges.motion.vec import Vec3, check_vec3

STOP_SAMPLES = 6
"""Samples of the braking trajectory at which the tool point is computed for B_s (see above)."""

GOAL_VELOCITY_STEP_S = 0.01
"""The joint target's velocity is (ik(p + v h) - ik(p)) / h with this h (s): the IK's own
derivative, so it keeps whatever the IK keeps (tool down, the redundancy's choice)."""

LEAD_M = 0.1
"""How far ahead of the commanded tool point (m) the joint target may lie along the setpoints' path.

When the arm's joint limits keep the command behind the setpoints, the joint target is
not the newest setpoint but the oldest one not yet within this distance of the commanded
tool point (at rest there: it is a waypoint), so the arm goes the agent's way (round its
own base, for one) instead of cutting across in joint space, where ruckig's path between
two configurations far apart bows off the Cartesian line (measured: several centimetres,
into the table on long moves).
"""

LOOKAHEAD_S = 0.03
"""A joint moving the way of its goal aims this far ahead of it (s, times its target velocity).

A time-synchronised ruckig profile ends every joint at its target at once, so a joint that
has nearly reached a goal that moves on waits for the slowest one: traced in the whole
loop, the UR5e's shoulder and elbow stood still while the pan caught up, then the pan
stalled in turn, the tool going at 0.1 m/s while the model went at 0.7.  A target a
moment ahead along the goal's motion keeps each joint going (the setpoint is also up to
an agent period, 8 ms, old when it is used).  A joint turning back aims at the goal
itself: a target ahead of it would carry the turn wide, off the table's plane.  Measured
in docs/fidelity.md (the one-process harness and the whole loop).
"""

TRANSIT_LIFT_M = 0.01
"""How far above the setpoint (m) the joint target lies while the setpoint moves fast, by
default (``lift``; the bridge's ``transit_lift_m``).

Between two joint targets ruckig's path bows off the Cartesian line, and a joint-space
stop bows more: sliding the disc on the table at 1 m/s, the command dipped 1 cm into
the table and the stop point past the workspace's floor, so the workspace guard braked
the arm (the Panda-like arm 32 times in the pace harness's 16 moves).  Carried this
little above the table the arm clears it, as a hand carrying a disc does; the lift fades
with the setpoint's speed, so a pick, a place and a hand at rest are on the table
(docs/safety.md, "The command's height off the table")."""
TRANSIT_LIFT_S = 0.02
"""The lift is the setpoint's horizontal speed times this (s), up to ``TRANSIT_LIFT_M``: full from 0.5 m/s
(the bridge's ``transit_lift_s``)."""

SUBDIVIDE_M = 0.02
"""Setpoints farther apart than this (m) reach the joint path through IK points this far apart along
the line between them, so a jump is driven along the line, not across in joint space."""

FOLLOW_GAIN = 10.0
"""How hard (1/s) each joint is pulled back onto the joint path's reference point, on top of the
path's own velocity there.  Measured: 5-15 /s track alike; 40 /s takes the joints to their
acceleration limits on the pull and the tool off the path (docs/fidelity.md)."""

FOLLOW_LEAD_S = 0.02
"""The joints aim at the reference point this far ahead of it (s, at its rate): the velocity
interface reaches a new target velocity over a few periods."""

PATH_MEMORY = 256
"""Setpoints remembered as waypoints (about 2 s at the agent's 120 Hz); beyond that the oldest are dropped."""

REACH_SLACK_RAD = 5e-3
"""A joint this little past its goal (rad) may still arrive moving on (``_reachable_speed``):
tracking a goal it is on, it sits either side of it by rounding and the servo's lag."""

LIMIT_MARGIN_RAD = 2e-3
"""Joint targets stay this far inside the joint range, so no trajectory presses on it."""

_REL_TOL = 1e-9
_FD_STEP_S = 1e-3  # s: the step of the finite differences in _cartesian


def _vec(name: str, x: Sequence[float], n: int) -> tuple[float, ...]:
    if len(x) != n:
        raise ValueError(f"{name} must be {n} numbers, got {len(x)}")
    out = tuple(float(v) for v in x)
    if not all(math.isfinite(v) for v in out):
        raise ValueError(f"{name} must be finite, got {out!r}")
    return out


class JointSmoother:
    """Online ruckig smoother of an arm's joints towards IK targets of Cartesian setpoints.

    ``arm``: the joint-space driver (its kinematics and ``joint_limits``); ``dt``: the
    control period (s); ``q0``: the starting joint positions (rad, at rest), default the
    arm's measured ``joints()``; ``lift``: the transit lift, (at most m, s of the setpoint's
    horizontal speed), ``TRANSIT_LIFT_M`` and ``TRANSIT_LIFT_S`` by default; ``path``: track
    along the setpoints' joint path (``JointPath``), or, False (the default), towards the
    joint target of the newest setpoint (or its waypoint, ``LEAD_M``) with ruckig's position
    interface.  ``floor``: with ``path``, the tool z (m) the path leads no lower than, from
    above it or from the lowest it already is (-inf: no floor).
    """

    def __init__(
        self,
        arm: JointDriver,
        dt: float = 0.001,
        q0: Sequence[float] | None = None,
        lift: tuple[float, float] = (TRANSIT_LIFT_M, TRANSIT_LIFT_S),
        path: bool = False,
        floor: float = -math.inf,
    ) -> None:
        if not (math.isfinite(dt) and 0.0 < dt <= 0.1):
            raise ValueError(f"dt must be in (0, 0.1] s, got {dt!r}")
        if len(lift) != 2 or not all(math.isfinite(x) and x >= 0.0 for x in lift):
            raise ValueError(f"lift must be two finite numbers >= 0 (m, s), got {lift!r}")
        self._lift_m, self._lift_s = float(lift[0]), float(lift[1])
        self._floor = float(floor)
        self._arm = arm
        self._jl: JointLimits = arm.joint_limits
        self._n = self._jl.dof
        self._dt = float(dt)
        self._jpath = JointPath(self._jl, self._dt) if path else None
        n = self._n
        self._otg = Ruckig(n, self._dt)
        self._inp = InputParameter(n)
        self._out = OutputParameter(n)
        self._offline = Ruckig(n)
        self._stop_inp = InputParameter(n)
        self._stop_traj = Trajectory(n)
        self._zero = (0.0,) * n
        self._configure_velocity(self._stop_inp, self._zero)
        self._stop_inp.current_position = self._zero
        self._lo = tuple(x + LIMIT_MARGIN_RAD for x in self._jl.lower)
        self._hi = tuple(x - LIMIT_MARGIN_RAD for x in self._jl.upper)
        self._error_count = 0
        self._fallback_count = 0
        self._last_error: str | None = None
        self.reset_joints(arm.joints() if q0 is None else q0)

    # ----------------------------------------------------------------- public API

    @property
    def arm(self) -> JointDriver:
        """The driver whose kinematics this smoother uses."""
        return self._arm

    @property
    def joint_limits(self) -> JointLimits:
        return self._jl

    @property
    def dt(self) -> float:
        """Control period (s)."""
        return self._dt

    @property
    def state(self) -> MotionState:
        """Commanded tool point: FK position (m), J qd (m/s), J qdd + J' qd (m/s^2), table frame."""
        return MotionState(self._p, self._v, self._a)

    @property
    def joint_state(self) -> tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]:
        """Commanded joints: q (rad), qd (rad/s), qdd (rad/s^2)."""
        return self._q, self._qd, self._qdd

    @property
    def mode(self) -> SmootherMode:
        return self._mode

    @property
    def error_count(self) -> int:
        """Number of ruckig failures (online and stopping estimates) since construction."""
        return self._error_count

    @property
    def fallback_count(self) -> int:
        """Number of online ruckig failures answered by braking (a subset of error_count)."""
        return self._fallback_count

    @property
    def last_error(self) -> str | None:
        return self._last_error

    def reset_joints(self, q: Sequence[float], arm: JointDriver | None = None) -> None:
        """Re-seat the arm at rest at joint positions ``q`` (rad); optionally with new
        kinematics ``arm`` (a re-mounted arm: same joints and limits, new base pose)."""
        if arm is not None:
            if arm.joint_limits != self._jl:
                raise ValueError("reset_joints: the new arm has other joint limits")
            self._arm = arm
        q0 = _vec("q", q, self._n)
        self._q, self._qd, self._qdd = q0, self._zero, self._zero
        self._write_state()
        self._otg.reset()
        self._config: tuple | None = None
        self._track_target: tuple | None = None
        self._goal_key: tuple | None = None
        self._goal_q: tuple[float, ...] | None = None
        self._goal_qd: tuple[float, ...] = self._zero
        self._shed_key: tuple | None = None
        self._fault_brake = False
        self._mode = SmootherMode.TRACK
        self._path: deque[tuple[Vec3, Vec3]] = deque(maxlen=PATH_MEMORY)
        self._path_tp: Vec3 | None = None
        self._path_short = False
        if self._jpath is not None:
            self._jpath.reset(q0)
        self._cartesian()

    def reset(self, p: Sequence[float]) -> None:
        """Re-seat at rest with the tool point at ``p`` (m): joints from the arm's IK near the current ones."""
        self.reset_joints(self._arm.ik(check_vec3("p", p), self._q))

    def step(
        self, target_p: Sequence[float], target_v: Sequence[float] = (0.0, 0.0, 0.0), v_scale: float = 1.0
    ) -> MotionState:
        """Advance one period towards the joint target of the Cartesian setpoint (``target_p`` m,
        ``target_v`` m/s) with the joint velocity limits scaled by ``v_scale`` (clamped to [0, 1];
        below MIN_V_SCALE: brake).  Non-finite inputs raise ValueError before anything changes."""
        tp = check_vec3("target_p", target_p)
        tv = check_vec3("target_v", target_v)
        s = float(v_scale)
        if not math.isfinite(s):
            raise ValueError(f"v_scale must be finite, got {v_scale!r}")
        s = min(max(s, 0.0), 1.0)
        if self._fault_brake:
            if not self._at_rest():
                return self._velocity_step(self._zero, SmootherMode.BRAKE)
            self._fault_brake = False
        if s < MIN_V_SCALE:
            return self._velocity_step(self._zero, SmootherMode.BRAKE)
        vmax = tuple(v * s for v in self._jl.max_velocity)
        if not self._feasible(vmax):
            return self._velocity_step(self._shed_target(s, vmax), SmootherMode.SHED)
        return self._track_step(tp, tv, s, vmax)

    def brake(self) -> MotionState:
        """One period of a stop of every joint to rest at the braking limits."""
        return self._velocity_step(self._zero, SmootherMode.BRAKE)

    def stopping(self) -> StopEstimate:
        """The stop at the joints' braking limits from the current command, by ruckig (T_s s, B_s m,
        the tool point where it ends); see the module docstring for the bound on B_s."""
        n, jl = self._n, self._jl
        q, qd, qdd = self._q, self._qd, self._qdd
        p0 = self._p
        if max(abs(x) for x in qd) == 0.0 and max(abs(x) for x in qdd) == 0.0:
            return StopEstimate(0.0, 0.0, p0, True)
        inp = self._stop_inp
        inp.current_velocity = qd
        inp.current_acceleration = qdd
        traj = self._stop_traj
        try:
            res = self._offline.calculate(inp, traj)
            failure = None if res >= 0 else f"stopping: ruckig returned {res!r}"
        except Exception as exc:  # noqa: BLE001 - any failure of the binding is a ruckig failure
            failure = f"stopping: {type(exc).__name__}: {exc}"
        if failure is not None:
            self._error_count += 1
            self._last_error = failure
            return self._stopping_bound()
        t_s = traj.duration
        fk, d_max, end = self._arm.fk, 0.0, p0
        for k in range(1, STOP_SAMPLES + 1):
            dq = traj.at_time(t_s * k / STOP_SAMPLES)[0]
            end = fk([q[i] + dq[i] for i in range(n)])
            d_max = max(d_max, math.dist(end, p0))
        # Peak joint speeds during the stop: |qd| can still grow by qdd^2 / (2 j) while the
        # acceleration is ramped round.
        vpk = [abs(qd[i]) + qdd[i] * qdd[i] / (2.0 * jl.brake_jerk[i]) for i in range(n)]
        apk = [max(abs(qdd[i]), jl.brake_acceleration[i]) for i in range(n)]
        rv = sum(r * v for r, v in zip(jl.reach, vpk))
        curv = sum(r * a for r, a in zip(jl.reach, apk)) + 3.0 * rv * sum(vpk)
        delta = t_s / STOP_SAMPLES
        return StopEstimate(t_s, d_max + delta * delta / 8.0 * curv, end, True)

    # ----------------------------------------------------------------- internals

    def _cartesian(self) -> None:
        """The tool point's position, velocity and acceleration from the joint command.

        By central differences of FK along the joint trajectory's Taylor expansion,
        q(t +- h) = q +- qd h + qdd h^2 / 2: v = (p+ - p-) / 2h and a = (p+ - 2p + p-) / h^2,
        both exact to O(h^2) (about 1e-9 of the values at h = ``_FD_STEP_S``), three FK
        evaluations instead of a Jacobian and its derivative.
        """
        q, qd, qdd, fk = self._q, self._qd, self._qdd, self._arm.fk
        p = fk(q)
        if max(abs(x) for x in qd) == 0.0 and max(abs(x) for x in qdd) == 0.0:
            self._p, self._v, self._a = p, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
            return
        h = _FD_STEP_S
        hh = 0.5 * h * h
        pp = fk([a + b * h + c * hh for a, b, c in zip(q, qd, qdd)])
        pm = fk([a - b * h + c * hh for a, b, c in zip(q, qd, qdd)])
        k1, k2 = 0.5 / h, 1.0 / (h * h)
        self._p = p
        self._v = ((pp[0] - pm[0]) * k1, (pp[1] - pm[1]) * k1, (pp[2] - pm[2]) * k1)
        self._a = (
            (pp[0] - 2.0 * p[0] + pm[0]) * k2,
            (pp[1] - 2.0 * p[1] + pm[1]) * k2,
            (pp[2] - 2.0 * p[2] + pm[2]) * k2,
        )

    def _write_state(self) -> None:
        self._inp.current_position = self._q
        self._inp.current_velocity = self._qd
        self._inp.current_acceleration = self._qdd

    def _configure_velocity(self, inp: InputParameter, target_v: tuple[float, ...]) -> None:
        inp.control_interface = ControlInterface.Velocity
        # Phase-synchronised: the joints stop together, along the way they were going (ruckig
        # falls back to time synchronisation when their motion is not in phase).  Each joint
        # stopping as fast as it can instead bent the tool's stop path off that way, down into
        # the table at the edge of reach, so the workspace guard braked every start there and
        # each brake took the tool further down (docs/fidelity.md).  T_s is the same either way:
        # the slowest joint's stop.
        inp.synchronization = Synchronization.Phase
        inp.max_velocity = self._jl.max_velocity
        inp.max_acceleration = self._jl.brake_acceleration
        inp.max_jerk = self._jl.brake_jerk
        inp.target_velocity = target_v
        inp.target_acceleration = self._zero

    def _at_rest(self) -> bool:
        return max(abs(x) for x in self._qd) <= 1e-9 and max(abs(x) for x in self._qdd) <= 1e-9

    def _feasible(self, vmax: tuple[float, ...]) -> bool:
        """Whether the position interface can start from the current state within the normal limits."""
        jl = self._jl
        for i in range(self._n):
            v, a, lim = self._qd[i], self._qdd[i], vmax[i] * (1.0 + _REL_TOL) + 1e-12
            if abs(a) > jl.max_acceleration[i] * (1.0 + _REL_TOL) + 1e-12:
                return False
            if abs(v) > lim or abs(v + a * abs(a) / (2.0 * jl.max_jerk[i])) > lim:
                return False
        return True

    def _shed_target(self, s: float, vmax: tuple[float, ...]) -> tuple[float, ...]:
        """Joint velocity to shed towards: the heading, scaled by one factor into the new limit."""
        key = (s, self._mode is SmootherMode.SHED)
        if self._shed_key == key:
            return self._shed_v
        jb = self._jl.brake_jerk
        heading = [self._qd[i] + self._qdd[i] * abs(self._qdd[i]) / (2.0 * jb[i]) for i in range(self._n)]
        k = 1.0
        for i, h in enumerate(heading):
            if h != 0.0:
                k = min(k, vmax[i] * (1.0 - 1e-6) / abs(h))
        self._shed_v = tuple(h * k for h in heading)
        self._shed_key = (s, True)
        return self._shed_v

    def _goal(self, tp: Vec3, tv: Vec3) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """Joint target (rad) and its velocity (rad/s) for the setpoint; IK only when it changed."""
        key = (tp, tv)
        if key != self._goal_key:
            arm = self._arm
            near = self._goal_q if self._goal_q is not None else self._q
            qg = tuple(min(max(x, lo), hi) for x, lo, hi in zip(arm.ik(tp, near), self._lo, self._hi))
            if tv != (0.0, 0.0, 0.0):
                h = GOAL_VELOCITY_STEP_S
                q2 = arm.ik((tp[0] + tv[0] * h, tp[1] + tv[1] * h, tp[2] + tv[2] * h), qg)
                qdg = tuple((b - a) / h for a, b in zip(qg, q2))
            else:
                qdg = self._zero
            self._goal_key, self._goal_q, self._goal_qd = key, qg, qdg
        return self._goal_q, self._goal_qd  # type: ignore[return-value]

    def _lead(self, tp: Vec3, tv: Vec3) -> tuple[Vec3, Vec3]:
        """The Cartesian target for this period: the newest setpoint, or the waypoint (``LEAD_M``)."""
        path = self._path
        if not path or path[-1][0] != tp:
            path.append((tp, tv))
        p = self._p
        while len(path) > 1 and math.dist(path[0][0], p) <= LEAD_M:
            path.popleft()
        if len(path) == 1:
            return tp, tv
        return path[0][0], (0.0, 0.0, 0.0)

    def _lifted(self, tp: Vec3, tv: Vec3) -> Vec3:
        lift = min(self._lift_m, math.hypot(tv[0], tv[1]) * self._lift_s)
        return (tp[0], tp[1], tp[2] + lift) if lift > 0.0 else tp  # clear of the table while moving

    def _path_step(self, tp: Vec3, tv: Vec3, s: float, vmax: tuple[float, ...]) -> MotionState:
        """Follow the reference point of the setpoints' joint path (``JointPath``): each joint at
        the path's velocity there, pulled onto it (``FOLLOW_GAIN``), by ruckig's velocity interface."""
        path, jl = self._jpath, self._jl
        assert path is not None
        tp = self._lifted(tp, tv)
        if self._mode is not SmootherMode.TRACK:
            # Back from a stop or a shed: the path starts again where the command is.
            path.reset(self._q)
            self._path_tp = None
        if tp != self._path_tp:
            start = self._path_tp if self._path_tp is not None else self._p
            parts = max(1, int(math.dist(start, tp) / SUBDIVIDE_M))
            arm = self._arm
            for k in range(1, parts + 1):
                f = k / parts
                p = (
                    start[0] + f * (tp[0] - start[0]),
                    start[1] + f * (tp[1] - start[1]),
                    start[2] + f * (tp[2] - start[2]),
                )
                q = tuple(min(max(x, lo), hi) for x, lo, hi in zip(arm.ik(p, path.last), self._lo, self._hi))
                z = arm.fk(q)[2]
                # A point beyond the arm's reach has its nearest reach drooping under the table
                # at the far end: the path ends above instead of leading the tool down there.
                self._path_short = z < self._floor and z < arm.fk(path.last)[2]
                if not self._path_short:
                    path.extend(q, turn_back=k == 1)
            self._path_tp = tp
        _, qdg = self._goal(tp, tv)
        # A path that ends short of the setpoint is to be stopped at, whatever the setpoint's speed.
        end_rate = 0.0 if self._path_short else max(abs(w) / v for w, v in zip(qdg, jl.max_velocity))
        path.step(s, end_rate, self._q)
        q_t, d = path.point(min(path.sigma + path.rate * FOLLOW_LEAD_S, path.end))
        target = []
        for i in range(self._n):
            w = d[i] * path.rate + FOLLOW_GAIN * (q_t[i] - self._q[i])
            room = (self._hi[i] - self._q[i]) if w > 0.0 else (self._q[i] - self._lo[i])
            u = stoppable_speed(room, jl.max_acceleration[i], jl.max_jerk[i])
            target.append(math.copysign(min(abs(w), u, vmax[i]), w))
        inp = self._inp
        if self._config != "follow":
            inp.control_interface = ControlInterface.Velocity
            # Time-synchronised: a joint that needs longer to reach its velocity holds the
            # others back along with it, so the tool keeps to the path (unsynchronised, the
            # one joint at its acceleration limit left the tool 2-3 cm above it).
            inp.synchronization = Synchronization.Time
            inp.max_velocity = jl.max_velocity
            inp.max_acceleration = jl.max_acceleration
            inp.max_jerk = jl.max_jerk
            inp.target_acceleration = self._zero
            self._config = "follow"
        inp.target_velocity = target
        if not self._tracked():
            return self._velocity_step(self._zero, SmootherMode.BRAKE)
        self._mode = SmootherMode.TRACK
        self._shed_key = None
        return self.state

    def _track_step(self, tp: Vec3, tv: Vec3, s: float, vmax: tuple[float, ...]) -> MotionState:
        if self._jpath is not None:
            return self._path_step(tp, tv, s, vmax)
        tp = self._lifted(tp, tv)
        qg, qdg = self._goal(*self._lead(tp, tv))
        jl = self._jl
        # One factor for the whole target velocity keeps its direction (the IK's path);
        # then, per joint, no faster toward a limit than a stop at the normal limits allows,
        # and no faster than the joint can arrive without a wind-up (per joint: one factor
        # would let the one joint at a turn hold all the others back).
        k = 1.0
        for w, vm in zip(qdg, vmax):
            if abs(w) > vm:
                k = min(k, vm / abs(w))
        qd_t, ahead = [], []
        for i, w in enumerate(qdg):
            w *= k
            a_i, j_i = jl.max_acceleration[i], jl.max_jerk[i]
            room = (self._hi[i] - qg[i]) if w > 0.0 else (qg[i] - self._lo[i])
            u = stoppable_speed(room, a_i, j_i)
            if w != 0.0:
                u = min(u, self._reachable_speed(i, qg[i], w))
            w = math.copysign(min(abs(w), u, vmax[i]), w)
            qd_t.append(w)
            # Aim where the goal will be a moment ahead (``LOOKAHEAD_S``) if the joint is
            # already moving its way (one turning back aims at the goal itself), and never
            # so far that the joint could not stop before its limit from there.
            lead = 0.0
            if w * self._qd[i] > 0.0:
                lead = min(abs(w) * LOOKAHEAD_S, max(0.0, room - stop_from_speed(abs(w), a_i, j_i)[1]))
            ahead.append(qg[i] + math.copysign(lead, w))
        target = (tuple(ahead), tuple(qd_t))
        key = ("track", s)
        replan = self._config != key
        inp = self._inp
        if replan:
            inp.control_interface = ControlInterface.Position
            inp.synchronization = Synchronization.Time
            inp.max_velocity = vmax
            inp.max_acceleration = jl.max_acceleration
            inp.max_jerk = jl.max_jerk
            inp.target_acceleration = self._zero
            self._config = key
        inp.target_position, inp.target_velocity = target
        if replan or target != self._track_target:
            self._into_track_envelope(vmax)
        self._track_target = None
        if not self._tracked():
            return self._velocity_step(self._zero, SmootherMode.BRAKE)
        self._track_target = target
        self._mode = SmootherMode.TRACK
        self._shed_key = None
        return self.state

    def _tracked(self) -> bool:
        """One tracking period at the normal limits; a ruckig failure is retried unsynchronised,
        and a second one is an online failure (the caller brakes).  Whether it tracked."""
        jl = self._jl
        failure = self._update(jl.max_acceleration, jl.max_jerk)
        if failure is None:
            return True
        self._error_count += 1
        self._last_error = f"track: {failure}"
        self._inp.synchronization = Synchronization.No
        failure = self._update(jl.max_acceleration, jl.max_jerk)
        self._config = None
        if failure is None:
            return True
        self._online_failure(f"track (unsynchronised): {failure}")
        return False

    def _reachable_speed(self, i: int, goal: float, w: float) -> float:
        """The largest speed (rad/s) joint ``i`` can have at ``goal`` (rad), moving in the sense of
        ``w``, without first moving away from it (at the normal limits; ``REACH_SLACK_RAD``).

        The current state (q, qd) lies on a start from rest ``e`` behind q, e the distance of
        a stop from qd (signed: negative when moving the other way, which must be stopped
        first), so the joint has ``(goal - q) + e`` of run-up to the goal.  A goal velocity
        beyond that is reached only by a wind-up, a loop away from the goal and back, which
        ruckig plans per joint: joints winding up while the others do not put the tool off
        the Cartesian path (measured: the tool up to 7 cm above the table and 4 cm below it).
        """
        jl, q, qd, qdd = self._jl, self._q[i], self._qd[i], self._qdd[i]
        a, j = jl.max_acceleration[i], jl.max_jerk[i]
        ahead = goal - q if w > 0.0 else q - goal
        if ahead < -REACH_SLACK_RAD:
            return 0.0  # passed it: arrive at rest rather than loop round to the goal's velocity
        u0 = qd + qdd * abs(qdd) / (2.0 * j)  # the speed once the acceleration is ramped out
        u0 = u0 if w > 0.0 else -u0
        e = stop_from_speed(abs(u0), a, j)[1]
        return stoppable_speed(ahead + (e if u0 > 0.0 else -e), a, j)

    def _into_track_envelope(self, vmax: tuple[float, ...]) -> None:
        """Hand ruckig a current state inside the position interface's limits (as in ``Smoother``:
        ruckig's own profiles end on v + a|a|/(2j) = vmax to an ulp, and 0.19.4 can fail to plan
        from an ulp outside)."""
        jl = self._jl
        v3, a3 = list(self._qd), list(self._qdd)
        for i in range(self._n):
            lim, v, a = vmax[i], v3[i], a3[i]
            a = max(-jl.max_acceleration[i], min(jl.max_acceleration[i], a))
            v = max(-lim, min(lim, v))
            j2 = 2.0 * jl.max_jerk[i]
            if abs(v + a * abs(a) / j2) > lim:
                span = 2.0 * lim * (1.0 - 1e-12)
                if abs(a * abs(a) / j2) > span:
                    a = math.copysign(math.sqrt(span * j2), a)
                    while abs(a * abs(a) / j2) > span:
                        a = math.nextafter(a, 0.0)
                drift = a * abs(a) / j2
                v = math.copysign(lim, drift) - drift
                while abs(v + drift) > lim:
                    v = math.nextafter(v, -drift)
            v3[i], a3[i] = v, a
        if tuple(v3) != self._qd or tuple(a3) != self._qdd:
            self._inp.current_velocity = v3
            self._inp.current_acceleration = a3

    def _velocity_step(self, target_v: tuple[float, ...], mode: SmootherMode) -> MotionState:
        key = ("velocity", target_v)
        if self._config != key:
            self._configure_velocity(self._inp, target_v)
            self._config = key
        failure = self._update(self._jl.brake_acceleration, self._jl.brake_jerk)
        if failure is None:
            self._mode = mode
            if mode is not SmootherMode.SHED:
                self._shed_key = None
            return self.state
        self._online_failure(f"{mode.value}: {failure}")
        if target_v != self._zero:
            return self._velocity_step(self._zero, SmootherMode.BRAKE)
        return self._fallback_step()

    def _update(self, amax: tuple[float, ...], jmax: tuple[float, ...]) -> str | None:
        """One online ruckig period; None on success, else why not (the output is checked first)."""
        try:
            res = self._otg.update(self._inp, self._out)
            failure = None if res >= 0 else f"ruckig returned {res!r}"
        except Exception as exc:  # noqa: BLE001
            failure = f"{type(exc).__name__}: {exc}".strip()
        out = self._out
        if failure is None:
            new = (tuple(out.new_position), tuple(out.new_velocity), tuple(out.new_acceleration))
            failure = self._implausible(new, amax, jmax)
        if failure is not None:
            self._otg.reset()
            self._config = None
            return failure
        out.pass_to_input(self._inp)
        self._q, self._qd, self._qdd = new
        self._cartesian()
        return None

    def _implausible(self, new: tuple, amax: tuple[float, ...], jmax: tuple[float, ...]) -> str | None:
        """Why ``new`` cannot follow the current joint state within one period, or None (as in ``Smoother``)."""
        (p1, v1, a1), dt = new, self._dt
        vlim = self._jl.max_velocity
        slack = 1.0 + 1e-6
        for i in range(self._n):
            p0, v0, a0 = self._q[i], self._qd[i], self._qdd[i]
            pn, vn, an = p1[i], v1[i], a1[i]
            j = jmax[i] * slack
            if not (abs(vn) <= vlim[i] * slack + 1e-9):
                return f"ruckig output velocity {vn!r} beyond the limit on joint {i}"
            if not (abs(an) <= max(abs(a0), amax[i]) * slack + 1e-9):
                return f"ruckig output acceleration {an!r} beyond the limit on joint {i}"
            if not (abs(an - a0) <= j * dt + 1e-9):
                return f"ruckig output jerk {(an - a0) / dt!r} beyond the limit on joint {i}"
            if not (abs(vn - v0 - 0.5 * dt * (a0 + an)) <= j * dt * dt * 0.25 + 1e-12):
                return f"ruckig output velocity step inconsistent on joint {i}"
            if not (abs(pn - p0 - 0.5 * dt * (v0 + vn)) <= j * dt**3 / 12.0 + 1e-9 + 8e-16 * (abs(p0) + abs(pn))):
                return f"ruckig output position step inconsistent on joint {i}"
        return None

    def _fallback_step(self) -> MotionState:
        jl, dt = self._jl, self._dt
        axes = [
            _fallback_brake_axis(self._q[i], self._qd[i], self._qdd[i], jl.brake_acceleration[i], jl.brake_jerk[i], dt)
            for i in range(self._n)
        ]
        self._q = tuple(x[0] for x in axes)
        self._qd = tuple(x[1] for x in axes)
        self._qdd = tuple(x[2] for x in axes)
        self._write_state()
        self._config = None
        self._mode = SmootherMode.FALLBACK
        self._cartesian()
        return self.state

    def _online_failure(self, message: str) -> None:
        self._error_count += 1
        self._last_error = message
        self._fallback_count += 1
        self._fault_brake = True

    def _stopping_bound(self) -> StopEstimate:
        """Closed-form bounds when ruckig cannot compute the stop: each joint's worst stop
        (``stopping.stopping_bound``'s per-axis formula), times its reach, summed."""
        jl, t_max, b = self._jl, 0.0, 0.0
        for i in range(self._n):
            amax, jmax, v, a = jl.brake_acceleration[i], jl.brake_jerk[i], self._qd[i], self._qdd[i]
            v_pk = abs(v) + a * a / (2.0 * jmax)
            t_i = abs(a) / jmax + v_pk / amax + amax / jmax
            t_max = max(t_max, t_i)
            b += jl.reach[i] * v_pk * t_i
        return StopEstimate(t_max, b, self._p, False)
