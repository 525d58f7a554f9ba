"""The motion bridge's per-period core: guards, watchdog, SSM and smoothing, without I/O.

The node (a thin Zenoh loop) owns the clock and the sockets.  It hands every agent
setpoint and every human hand sample to ``offer_setpoint`` / ``offer_human`` as they
arrive, stamped with their arrival time, and once per control period calls ``step`` and
sends the returned command to the driver::

    core = BridgeCore(limits, ssm_config, bridge_config, start_p=driver.actual())
    # in the subscribers:   core.offer_setpoint(time.monotonic(), msg["p"], msg["vel"])
    #                       core.offer_human(time.monotonic(), msg["p"], msg.get("vel"))
    # every 1/rate_hz s:    cmd = core.step(time.monotonic()); driver.command(cmd.p, cmd.v, cmd.a)

Frames and units: positions are metres in the table frame (x along the table, origin at
its centre; y across, 0 at side A's edge; z up from the table top), velocities m/s,
accelerations m/s^2, times seconds on one monotonic clock (the caller's).  One ``step``
call is one control period of ``1 / rate_hz`` seconds: the smoother advances by exactly
that much per call whatever ``now`` says, ``now`` only ages the inputs.

Each period (see docs/safety.md, "The bridge core"):

1. ruckig's stop from the current commanded state (``Smoother.stopping``): T_s, B_s and
   the stop point;
2. the separation monitor's decision from the commanded state and the latest usable
   human sample (skipped in solo mode);
3. one smoother period: ``brake()`` on a protective stop, on a stale setpoint (the
   watchdog) or when the stop point would leave the workspace; otherwise
   ``step(setpoint, setpoint velocity, v_scale)``.

Nothing here raises once constructed: ``offer_*`` return False for input they refuse
and count it; ``step`` answers any internal failure by braking, and counts it.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from bridges.motion.drivers.base import JointDriver, JointLimits
from bridges.motion.joint_smoother import TRANSIT_LIFT_M, TRANSIT_LIFT_S, JointSmoother
from bridges.motion.limits import MotionLimits
from bridges.motion.separation import HumanVelocityFilter, SeparationConfig, SeparationMonitor, SsmState
from bridges.motion.smoother import Smoother
from bridges.motion.stopping import stoppable_speed
from bridges.motion.vec import Vec3, as_number, as_vec3, is_finite3
from papac_net.config import check_params, param

# Arrival stamps may be up to this much later than the ``now`` of the step that reads
# them (a subscriber thread stamps a message after the loop read its clock).  An input
# claiming to arrive later than that is a clock fault; it would otherwise look fresh
# forever, so it is treated as unusable instead.
CLOCK_SLACK_S = 0.005

WALL_EPS_M = 1e-6
"""The workspace guard's rounding slack (m): on a stop point of a state at rest, and on a
setpoint (a tool point read back from forward kinematics lies on the table's plane only
to rounding, z = -4e-16 m, and an agent that re-anchors to it must not be refused)."""


class Mode(enum.StrEnum):
    """What the bridge is doing with the hand this period (the ``bridge/<id>/state`` mode)."""

    TRACKING = "tracking"  # following the setpoint at full speed
    SLOWED = "slowed"  # following it with the velocity limit scaled by SSM
    PROTECTIVE_STOP = "protective_stop"  # SSM: braking at the braking limits, or held at rest
    WATCHDOG_STOP = "watchdog_stop"  # the bridge's own guards: no fresh setpoint, or the
    # commanded motion would leave the workspace


@dataclass(frozen=True, slots=True)
class BridgeConfig:
    """Parameters of the bridge core; validated on construction (ConfigError, a ValueError, names the field)."""

    # >= 10 Hz: the smoother's period is at most 0.1 s.
    rate_hz: float = param(1000.0, "Hz", "driver", ">= 10", "control rate; one step() per period")
    setpoint_timeout_s: float = param(
        0.1, "s", "design", "positive", "watchdog: no setpoint accepted for longer than this -> brake to rest and hold"
    )
    workspace_min: tuple[float, float, float] = param(
        (-0.9, -0.1, 0.0),
        "m",
        "table geometry",
        "< workspace_max",
        "lower corner of the box setpoints must lie in (table x +-0.825, y 0..0.836, z from the top)",
        axes="xyz",
    )
    workspace_max: tuple[float, float, float] = param(
        (0.9, 0.95, 0.3), "m", "table geometry", "any", "upper corner of that box", axes="xyz"
    )
    jump_slack_m: float = param(
        0.02,
        "m",
        "design",
        "nonneg",
        "a setpoint farther (per axis) than max_velocity * elapsed + this from the last accepted one is a jump",
    )
    rebase_after_s: float = param(
        0.2,
        "s",
        "design",
        "positive",
        "a far stream that stays self-consistent this long replaces the old one (counted as a rebase)",
    )
    tracker_timeout_s: float = param(
        0.5,
        "s",
        "design",
        "positive",
        "a human sample older than this is unusable: the monitor sees no human (and stops)",
    )
    tracker_latency_s: float = param(
        0.02,
        "s",
        "measured, deployment",
        "nonneg",
        "capture-to-arrival latency of human samples, added to each sample's age since arrival",
    )
    human_margin_m: float = param(
        3.0, "m", "design", "positive", "human samples are accepted within the workspace grown by this on every side"
    )
    held_lag_m: float = param(
        0.05,
        "m",
        "design",
        "positive",
        "while SLOWED, held is reported once the command lags the setpoint by more than this",
    )
    joint_stop_slack_m: float = param(
        0.01,
        "m",
        "design; joint-space stops measured to bow up to 9 mm",
        "nonneg",
        "with joint-space smoothing, a stop may end this far outside the workspace before the workspace guard"
        " brakes: a joint-space stop's tool path bows off the straight line by millimetres",
    )
    transit_lift_m: float = param(
        TRANSIT_LIFT_M,
        "m",
        "measured: the pace harness's 16 moves, workspace brakes 36 -> 0 on both arms (docs/safety.md)",
        "[0, 0.03]",
        "with joint-space smoothing, the joint target lies up to this far above a setpoint moving at speed, so"
        " the arm's joint-space path clears the table (0: on the table)",
    )
    transit_lift_s: float = param(
        TRANSIT_LIFT_S,
        "s",
        "measured with transit_lift_m: full lift from 0.5 m/s (docs/safety.md)",
        "[0, 1]",
        "the lift is the setpoint's horizontal speed times this, up to transit_lift_m; a pick, a place and a"
        " hand at rest are on the table",
    )
    path_tracking: bool = param(
        False,
        "",
        "measured: the pace harness and the whole loop (docs/fidelity.md, the setpoints' path in joint space)",
        "any",
        "with joint-space smoothing, the joints follow a reference point along the setpoints' joint path"
        " (bridges/motion/joint_path.py) instead of the joint target of the newest setpoint",
    )
    require_human: bool = param(
        True, "", "deployment", "any", "false: solo mode, track without SSM until a human sample first arrives"
    )

    def __post_init__(self) -> None:
        check_params(self)

    @property
    def dt(self) -> float:
        """Control period (s)."""
        return 1.0 / self.rate_hz


@dataclass(frozen=True, slots=True)
class Command:
    """The bridge's output for one period, and why.

    ``p`` (m), ``v`` (m/s), ``a`` (m/s^2): the commanded hand state at the end of this
    period (ruckig's output), table frame; send it to the driver.  ``mode``: see
    ``Mode``.  ``v_scale``: the velocity-limit scale applied, 0 while stopped, 1 in
    solo mode.  ``separation_m``: distance from the tool point the monitor judged (at the
    start of the period: the commanded one, or the measured one where that is nearer the
    human) to the human sample used; inf when no usable
    sample exists (none yet, or older than ``tracker_timeout_s``).  ``s_p_m``: the
    protective separation distance S_p the monitor required; inf when it had no usable
    human sample (no distance would do), 0.0 in solo mode (nothing is required).
    ``held``: the bridge is holding the hand back from the agent's setpoint: a stop
    (protective or watchdog), or SLOWED with the command more than ``held_lag_m`` from
    the setpoint.  ``reason``: a short human-readable why, for logs.  ``joints``: with
    joint-space smoothing, the joint command (q rad, qd rad/s, qdd rad/s^2) whose forward
    kinematics ``p``, ``v``, ``a`` are; None with Cartesian smoothing.
    """

    p: Vec3
    v: Vec3
    a: Vec3
    mode: Mode
    v_scale: float
    separation_m: float
    s_p_m: float
    held: bool
    reason: str
    joints: tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]] | None = None


class BridgeCore:
    """One motion bridge: setpoint guards, watchdog, separation monitoring, ruckig smoothing.

    ``limits``: the hand's motion limits.  ``ssm``: separation-monitor parameters; its
    ``loop_period_s`` must equal ``1 / cfg.rate_hz`` (the monitor's reaction time and its
    resume hold count periods).  ``start_p`` (m, table frame): where the hand is now, at
    rest (the driver's measured pose); it may lie outside the workspace.  ``arm``: a
    driver with the joint-space capability (``JointDriver``): then the smoother works in
    its joint space (``JointSmoother``, from the arm's measured joints, ``start_p`` unused)
    and ``limits`` bound only the setpoints (jump test, target velocity); None: Cartesian
    smoothing within ``limits``.  Raises ValueError for inconsistent arguments; nothing
    after construction raises.
    """

    def __init__(
        self,
        limits: MotionLimits,
        ssm: SeparationConfig,
        cfg: BridgeConfig,
        start_p: Sequence[float],
        arm: JointDriver | None = None,
    ) -> None:
        dt = cfg.dt
        if abs(ssm.loop_period_s - dt) > 1e-9 * dt:
            raise ValueError(
                f"SeparationConfig.loop_period_s ({ssm.loop_period_s!r} s) must equal "
                f"1 / BridgeConfig.rate_hz ({dt!r} s)"
            )
        p0 = as_vec3(start_p)
        if p0 is None or not is_finite3(p0):
            raise ValueError(f"start_p must be 3 finite numbers (m), got {start_p!r}")
        self._limits = limits
        self._cfg = cfg
        self._smoother: Smoother | JointSmoother
        if arm is not None:
            lift = (cfg.transit_lift_m, cfg.transit_lift_s)
            # Half the joint-stop slack under the floor: from rest there, a start has the other
            # half before the workspace guard brakes it.
            floor = cfg.workspace_min[2] - 0.5 * cfg.joint_stop_slack_m
            self._smoother = JointSmoother(arm, dt, lift=lift, path=cfg.path_tracking, floor=floor)
            p0 = self._smoother.state.p
        else:
            self._smoother = Smoother(limits, dt)
            self._smoother.reset(p0)
        # Starts in PROTECTIVE_STOP: with a human required, motion begins only after the
        # separation has been clear for resume_hold_s.
        self._monitor = SeparationMonitor(ssm, limits)
        self._filter = HumanVelocityFilter()
        self._vmax = limits.max_velocity
        self._lo, self._hi = cfg.workspace_min, cfg.workspace_max
        grow = cfg.human_margin_m
        self._h_lo = tuple(x - grow for x in cfg.workspace_min)
        self._h_hi = tuple(x + grow for x in cfg.workspace_max)

        # The accepted setpoint: position, target velocity handed to ruckig, arrival time.
        self._sp_p: Vec3 | None = None
        self._sp_v: Vec3 = (0.0, 0.0, 0.0)
        self._sp_t = -math.inf
        # A far stream being watched for self-consistency: (start time, last p, last t).
        self._cand: tuple[float, Vec3, float] | None = None
        # The latest human sample: position and arrival time; None until the first.
        self._h_p: Vec3 | None = None
        self._h_t = -math.inf

        # Onset detection: the start counts as stopped for every reason, so the initial
        # hold (no setpoint yet, no human yet) is not an event.
        self._was_ssm_stop = True
        self._was_watchdog = True
        self._was_wall = False
        #: Set by the loop while it drops setpoints to brake before a side change: that
        #: stop is a relocation (counted there), not a watchdog fault.
        self.relocating = False
        self._counters: dict[str, int] = {
            name: 0
            for name in (
                "periods",
                "setpoints_accepted",
                "rejected_malformed",
                "rejected_non_finite",
                "rejected_workspace",
                "rejected_jump",
                "rebases",
                "human_accepted",
                "human_rejected_malformed",
                "human_rejected_non_finite",
                "human_rejected_box",
                "protective_stops",
                "watchdog_stops",
                "workspace_brakes",
                "step_errors",
                *(f"periods_{m.value}" for m in Mode),
            )
        }
        self._min_sep = math.inf
        self._min_margin = math.inf
        self._last_error: str | None = None
        z = (0.0, 0.0, 0.0)
        self._last = Command(p0, z, z, Mode.WATCHDOG_STOP, 0.0, math.inf, math.inf, True, "not started", self._joints())

    # ----------------------------------------------------------------- read-only views

    @property
    def config(self) -> BridgeConfig:
        return self._cfg

    @property
    def limits(self) -> MotionLimits:
        return self._limits

    @property
    def dt(self) -> float:
        """Control period (s)."""
        return self._cfg.dt

    @property
    def joint_limits(self) -> JointLimits | None:
        """The arm's joint limits with joint-space smoothing, else None."""
        sm = self._smoother
        return sm.joint_limits if isinstance(sm, JointSmoother) else None

    @property
    def last_command(self) -> Command:
        """The command the last ``step`` returned (before the first: the start pose, at rest)."""
        return self._last

    @property
    def setpoint(self) -> Vec3 | None:
        """The accepted setpoint position (m) the hand is steered to, None before the first."""
        return self._sp_p

    @property
    def solo(self) -> bool:
        """Whether the bridge is in solo mode now (require_human false and no human sample ever)."""
        return not self._cfg.require_human and self._h_p is None

    @property
    def counters(self) -> dict[str, int]:
        """Event counters since construction (a copy; names are stable, see docs/safety.md).

        ``ruckig_errors``/``ruckig_fallbacks`` are the smoother's ``error_count`` (every
        ruckig failure, recovered or not) and ``fallback_count`` (failures answered by
        braking).
        """
        c = dict(self._counters)
        c["ruckig_errors"] = self._smoother.error_count
        c["ruckig_fallbacks"] = self._smoother.fallback_count
        return c

    @property
    def watchdog_stops(self) -> int:
        """The ``watchdog_stops`` counter, without copying every counter (read each period)."""
        return self._counters["watchdog_stops"]

    @property
    def setpoint_arrival(self) -> float:
        """Arrival (s, the caller's clock) of the last accepted setpoint; -inf before the first."""
        return self._sp_t

    @property
    def stats(self) -> dict[str, float]:
        """``min_separation_m``, ``min_margin_m`` (separation - S_p) over the periods with a usable human sample."""
        return {"min_separation_m": self._min_sep, "min_margin_m": self._min_margin}

    @property
    def last_error(self) -> str | None:
        """The latest internal failure (step) or ruckig failure message, for logs."""
        return self._last_error or self._smoother.last_error

    # ----------------------------------------------------------------- inputs

    def reset(self, p: Sequence[float], arm: JointDriver | None = None) -> None:
        """Re-seat the hand at rest at ``p`` (m), e.g. a new driver's measured pose after a side change.

        With joint-space smoothing, ``arm`` is the new driver (its measured joints are the
        new start, ``p`` is then unused) or None to re-seat the joints by IK of ``p``.

        Forgets the accepted setpoint and any far stream being watched: the next valid
        setpoint is accepted like the first (no jump test against the old side's), and
        until it arrives the watchdog holds the hand.  Keeps the human sample, the
        monitor's state, the counters and the stats.  The command stream restarts at
        ``p``, so it is continuous only if ``p`` is where the hand already was.  Raises
        ValueError, changing nothing, if ``p`` is not three finite numbers.
        """
        p0 = as_vec3(p)
        if p0 is None or not is_finite3(p0):
            raise ValueError(f"p must be 3 finite numbers (m), got {p!r}")
        sm = self._smoother
        if isinstance(sm, JointSmoother) and arm is not None:
            sm.reset_joints(arm.joints(), arm)
            p0 = sm.state.p
        else:
            sm.reset(p0)
            p0 = sm.state.p
        self._sp_p, self._sp_v, self._sp_t = None, (0.0, 0.0, 0.0), -math.inf
        self._cand = None
        self._was_watchdog, self._was_wall = True, False  # waiting for the first setpoint is not an event
        z = (0.0, 0.0, 0.0)
        self._last = Command(p0, z, z, Mode.WATCHDOG_STOP, 0.0, math.inf, math.inf, True, "reset", self._joints())

    def offer_setpoint(self, now: float, p: Sequence[float], v: Sequence[float] = (0.0, 0.0, 0.0)) -> bool:
        """Offer an agent setpoint: position ``p`` (m) and velocity ``v`` (m/s), arrived at ``now`` (s).

        Accepted (True) when ``p`` and ``v`` are three finite numbers each, ``p`` lies in
        the workspace box (to 1 um of rounding, then put on the wall), and ``p`` is not a
        jump: on no axis farther from the last accepted setpoint than
        max_velocity * (now - its arrival) + jump_slack_m.  A jump
        is refused unless the jumps so far form a stream that has stayed self-consistent
        (each within the same bound of its predecessor) for rebase_after_s: then the
        bridge re-bases on it.  Refusals return False, change nothing the hand follows,
        and are counted as rejected_malformed / _non_finite / _workspace / _jump.
        """
        try:
            return self._offer_setpoint(now, p, v)
        except Exception as exc:  # noqa: BLE001 - never raise into the subscriber
            self._last_error = f"offer_setpoint: {type(exc).__name__}: {exc}"
            return self._reject("rejected_malformed")

    def offer_human(self, now: float, p: Sequence[float], vel: Sequence[float] | None = None) -> bool:
        """Offer a human hand sample: position ``p`` (m), arrived at ``now`` (s).

        Accepted (True) when ``p`` is three finite numbers within the workspace grown by
        human_margin_m on every side (beyond that it is a glitch, not a hand at this
        table; refusing it is the fail-safe choice: the sample ages and the monitor slows,
        then stops).  ``vel`` (m/s), the tracker's own estimate, is only validated (it
        must be three finite numbers if given): the monitor uses the velocity filtered
        from the positions and arrival times, which docs/safety.md characterises.
        Refusals are counted as human_rejected_malformed / _non_finite / _box.
        """
        try:
            return self._offer_human(now, p, vel)
        except Exception as exc:  # noqa: BLE001
            self._last_error = f"offer_human: {type(exc).__name__}: {exc}"
            return self._reject("human_rejected_malformed")

    # ----------------------------------------------------------------- the period

    def step(self, now: float, actual: Sequence[float] | None = None) -> Command:
        """Run one control period at time ``now`` (s, monotonic); return the command for it.

        ``actual`` (m, table frame): the driver's measured tool point, if it has one; the
        separation monitor then judges whichever of it and the commanded tool point is
        nearer the human (an arm lagging its command is not where the command says).
        """
        try:
            cmd = self._step(float(now), actual)
        except Exception as exc:  # noqa: BLE001 - the loop must get a command, and the safe one is a stop
            self._counters["step_errors"] += 1
            self._last_error = f"step: {type(exc).__name__}: {exc}"
            cmd = self._emergency_stop()
        self._counters["periods"] += 1
        self._counters[f"periods_{cmd.mode.value}"] += 1
        self._last = cmd
        return cmd

    # ----------------------------------------------------------------- internals

    def _reject(self, counter: str) -> bool:
        self._counters[counter] += 1
        return False

    def _jump(self, ref_p: Vec3, ref_t: float, p: Vec3, t: float) -> bool:
        """Whether ``p`` at ``t`` is farther than the hand could have gone from ``ref_p`` at ``ref_t``."""
        elapsed = max(t - ref_t, 0.0)
        slack = self._cfg.jump_slack_m
        vmax = self._vmax
        return (
            abs(p[0] - ref_p[0]) > vmax[0] * elapsed + slack
            or abs(p[1] - ref_p[1]) > vmax[1] * elapsed + slack
            or abs(p[2] - ref_p[2]) > vmax[2] * elapsed + slack
        )

    def _near_hand(self, p: Vec3) -> bool:
        """Whether ``p`` is within twice ``jump_slack_m`` of the commanded hand on every axis.

        Such a setpoint is no jump whatever the last accepted one was: it asks for no
        motion to speak of.  It is what an agent sends when it re-anchors to the hand the
        bridge held back or an arm's limits slowed (``hand/<id>/actual`` is the commanded
        tool point to within the tracking error, plus its motion during the publishing
        latency); refusing it as a jump would starve the watchdog for ``rebase_after_s``.
        """
        h, slack = self._smoother.state.p, self._cfg.jump_slack_m * 2.0
        return abs(p[0] - h[0]) <= slack and abs(p[1] - h[1]) <= slack and abs(p[2] - h[2]) <= slack

    def _offer_setpoint(self, now: float, p: Any, v: Any) -> bool:
        p3, v3 = as_vec3(p), as_vec3(v)
        try:
            t = as_number(now)
        except (TypeError, ValueError, OverflowError):
            return self._reject("rejected_malformed")
        if p3 is None or v3 is None:
            return self._reject("rejected_malformed")
        if not (is_finite3(p3) and is_finite3(v3) and math.isfinite(t)):
            return self._reject("rejected_non_finite")
        lo, hi, eps = self._lo, self._hi, WALL_EPS_M
        if not all(lo[i] - eps <= p3[i] <= hi[i] + eps for i in range(3)):
            return self._reject("rejected_workspace")
        # Within rounding of a wall is on it: the hand is never sent past one.
        p3 = (min(max(p3[0], lo[0]), hi[0]), min(max(p3[1], lo[1]), hi[1]), min(max(p3[2], lo[2]), hi[2]))
        if self._sp_p is not None and self._jump(self._sp_p, self._sp_t, p3, t) and not self._near_hand(p3):
            cand = self._cand
            if cand is not None and not self._jump(cand[1], cand[2], p3, t):
                cand = (cand[0], p3, t)
            else:
                cand = (t, p3, t)
            # Half a period of slack, so that a stream at exactly the period boundary is
            # not held off by rounding of the arrival stamps.
            if t - cand[0] < self._cfg.rebase_after_s - 0.5 * self._cfg.dt:
                self._cand = cand
                return self._reject("rejected_jump")
            self._counters["rebases"] += 1
        # Accepted (consistent, first, or re-based): any far stream being watched was noise.
        self._cand = None
        self._sp_p, self._sp_v, self._sp_t = p3, self._target_velocity(p3, v3), t
        self._counters["setpoints_accepted"] += 1
        return True

    def _target_velocity(self, p: Vec3, v: Vec3) -> Vec3:
        """The setpoint's velocity, as the target ruckig should reach at ``p``.

        Clipped per axis to the velocity limit and, towards a workspace wall, to the speed
        from which a stop at the normal limits still ends inside the box: a velocity that
        points out of the box at its edge is the agent's extrapolation, not a state to
        steer to (ruckig would reach p at that speed and carry on through the wall).
        The smoother clips again into the scaled limit.
        """
        lim = self._limits
        out = []
        for i in range(3):
            vi = max(-self._vmax[i], min(self._vmax[i], v[i]))
            if vi != 0.0:
                room = (self._hi[i] - p[i]) if vi > 0.0 else (p[i] - self._lo[i])
                u = stoppable_speed(room, lim.max_acceleration[i], lim.max_jerk[i])
                vi = math.copysign(min(abs(vi), u), vi)
            out.append(vi)
        return (out[0], out[1], out[2])

    def _offer_human(self, now: Any, p: Any, vel: Any) -> bool:
        p3 = as_vec3(p)
        try:
            t = as_number(now)
        except (TypeError, ValueError, OverflowError):
            return self._reject("human_rejected_malformed")
        if p3 is None:
            return self._reject("human_rejected_malformed")
        if vel is not None:
            v3 = as_vec3(vel)
            if v3 is None:
                return self._reject("human_rejected_malformed")
            if not is_finite3(v3):
                return self._reject("human_rejected_non_finite")
        if not (is_finite3(p3) and math.isfinite(t)):
            return self._reject("human_rejected_non_finite")
        lo, hi = self._h_lo, self._h_hi
        if not (lo[0] <= p3[0] <= hi[0] and lo[1] <= p3[1] <= hi[1] and lo[2] <= p3[2] <= hi[2]):
            return self._reject("human_rejected_box")
        if self._h_p is None and not self._cfg.require_human:
            # Leaving solo mode: judge the first sample on its separation alone (a near
            # human stops the hand at once, a far one does not interrupt the work).
            self._monitor.reset(start_stopped=False)
        self._filter.update(t, p3)
        self._h_p, self._h_t = p3, t
        self._counters["human_accepted"] += 1
        return True

    def _leaves_workspace(self, p: Vec3, stop_point: Vec3) -> bool:
        """Whether braking now would end outside the workspace, farther out than the hand already is.

        "Farther out than the hand already is" lets a hand that starts (or came to rest)
        outside the box move back in instead of being braked forever.
        """
        lo, hi = self._lo, self._hi
        # The joint-space slack is off the wall, not off the hand: measured from the hand
        # it would let each brake-and-go cycle ratchet the hand that much further out.
        slack = self._cfg.joint_stop_slack_m if self.joint_limits is not None else 0.0
        for i in range(3):
            s = stop_point[i]
            if s > max(hi[i] + slack, p[i]) + WALL_EPS_M or s < min(lo[i] - slack, p[i]) - WALL_EPS_M:
                return True
        return False

    def _heading(self, p: Vec3) -> Vec3 | None:
        """Where the hand is being steered, for the slowed band: the setpoint's velocity, or,
        with the setpoint at rest, the way to it; None before the first setpoint."""
        sp, sv = self._sp_p, self._sp_v
        if sp is None:
            return None
        if sv != (0.0, 0.0, 0.0):
            return sv
        return (sp[0] - p[0], sp[1] - p[1], sp[2] - p[2])

    def _joints(self) -> tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]] | None:
        sm = self._smoother
        return sm.joint_state if isinstance(sm, JointSmoother) else None

    def _step(self, now: float, actual: Sequence[float] | None) -> Command:
        cfg, sm, c = self._cfg, self._smoother, self._counters
        p, v, _ = sm.state
        stop = sm.stopping()

        # Watchdog.  NaN ages compare False, so a broken clock reads as stale.
        sp_age = now - self._sp_t
        watchdog = not (-CLOCK_SLACK_S <= sp_age <= cfg.setpoint_timeout_s)

        # Separation monitoring.
        if self.solo:
            ssm_state, v_scale, sep, s_p, why = SsmState.TRACKING, 1.0, math.inf, 0.0, "solo: no human tracked"
        else:
            human_p, human_v, age = None, None, 0.0
            since = now - self._h_t
            if -CLOCK_SLACK_S <= since and since + cfg.tracker_latency_s <= cfg.tracker_timeout_s:
                human_p, human_v, age = self._h_p, self._filter.velocity, max(since, 0.0) + cfg.tracker_latency_s
            judged = p
            if human_p is not None and actual is not None:
                x = as_vec3(actual)
                # The worse of the two: the measured tool point where it is nearer the human.
                # It follows the command (within the tracking error, in Z_r), so the
                # commanded velocity and stop (T_s, B_s) are its own too.
                if x is not None and is_finite3(x) and math.dist(x, human_p) < math.dist(p, human_p):
                    judged = x
            d = self._monitor.step(judged, v, human_p, human_v, age, stop.time_s, stop.distance_m, self._heading(p))
            ssm_state, v_scale, why = d.state, d.v_scale, d.reason
            sep = d.separation_m if math.isfinite(d.separation_m) else math.inf
            s_p = d.protective_distance_m if math.isfinite(d.protective_distance_m) else math.inf
            if math.isfinite(sep) and math.isfinite(s_p):
                self._min_sep = min(self._min_sep, sep)
                self._min_margin = min(self._min_margin, sep - s_p)
        ssm_stop = ssm_state is SsmState.PROTECTIVE_STOP
        wall = not ssm_stop and not watchdog and self._leaves_workspace(p, stop.stop_point)

        # Onsets: each reason counted when it starts, whichever one is reported.
        c["protective_stops"] += ssm_stop and not self._was_ssm_stop
        c["watchdog_stops"] += watchdog and not self._was_watchdog and not self.relocating
        c["workspace_brakes"] += wall and not self._was_wall
        self._was_ssm_stop, self._was_watchdog, self._was_wall = ssm_stop, watchdog, wall

        if ssm_stop or watchdog or wall:
            if ssm_stop:
                mode = Mode.PROTECTIVE_STOP
            else:
                mode = Mode.WATCHDOG_STOP
                why = (
                    "no setpoint yet"
                    if self._sp_p is None
                    else f"no fresh setpoint for {sp_age:.3f} s"
                    if watchdog
                    else "the stop point would leave the workspace"
                )
            out = sm.brake()
            return Command(out.p, out.v, out.a, mode, 0.0, sep, s_p, True, why, self._joints())
        assert self._sp_p is not None  # fresh => a setpoint was accepted (and under -O, step() would catch it)
        out = sm.step(self._sp_p, self._sp_v, v_scale)
        if ssm_state is SsmState.SLOWED:
            sp = self._sp_p
            lag = math.sqrt((out.p[0] - sp[0]) ** 2 + (out.p[1] - sp[1]) ** 2 + (out.p[2] - sp[2]) ** 2)
            return Command(
                out.p, out.v, out.a, Mode.SLOWED, v_scale, sep, s_p, lag > cfg.held_lag_m, why, self._joints()
            )
        return Command(out.p, out.v, out.a, Mode.TRACKING, v_scale, sep, s_p, False, why, self._joints())

    def _emergency_stop(self) -> Command:
        """The answer to an unexpected failure inside step: brake, or at worst repeat the state."""
        try:
            out = self._smoother.brake()
        except Exception as exc:  # noqa: BLE001
            self._last_error = f"{self._last_error}; brake: {type(exc).__name__}: {exc}"
            out = self._smoother.state
        return Command(
            out.p,
            out.v,
            out.a,
            Mode.WATCHDOG_STOP,
            0.0,
            math.inf,
            math.inf,
            True,
            "internal error: braking",
            self._joints(),
        )
