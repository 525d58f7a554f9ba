"""Jerk-limited smoothing of the agent's hand setpoints with ruckig, and stopping estimates.

All positions are metres in the table frame, velocities m/s, accelerations m/s^2, jerks
m/s^3, times seconds; vectors are (x, y, z) with one ruckig degree of freedom per axis.

The motion bridge calls, once per control period (``dt``, 1 ms by default)::

    stop = smoother.stopping()               # T_s, B_s for the separation monitor
    decision = monitor.step(..., stop.time_s, stop.distance_m)
    if decision.state is SsmState.PROTECTIVE_STOP:
        p, v, a = smoother.brake()
    else:
        p, v, a = smoother.step(target_p, target_v, decision.v_scale)

and sends (p, v, a) to the driver.  The smoother runs ruckig's online interface: each
period it updates the InputParameter, calls ``Ruckig.update(inp, out)`` and feeds the
result back with ``out.pass_to_input(inp)``, so ruckig re-plans only when the target,
the limits or the interface change.

Modes (``Smoother.mode``):

* TRACK - position interface towards (target_p, target_v) under the normal limits with
  the velocity limit scaled by ``v_scale``.
* SHED - ``v_scale`` was lowered under the current speed.  Handed a state outside its
  limits, the position interface would prepend its own brake profile at the *normal*
  limits; speed the monitor asked to lose should go at the braking limits, so the
  velocity interface sheds the excess there, towards the current heading scaled into
  the new limit, and hands back to TRACK as soon as the state is feasible under the
  normal limits.
* BRAKE - velocity interface to rest at the braking limits (``brake()``, ``v_scale`` 0).
* FALLBACK - ruckig failed even to brake; a small per-axis jerk-limited brake written
  here stops the hand.  Never seen in practice; it exists so that no ruckig failure turns
  into an exception or a jump in the commanded motion.

Every ruckig failure (a Result < 0, the exception the Python binding raises instead -
RuckigError for invalid input, ValueError for a result code its enum lacks - or an output
that does not follow from the current state within the limits) is counted in
``error_count``.  A current state beyond the position interface's limits by rounding is
moved onto them before TRACK has ruckig plan from it (0.19.4 fails on some such states;
see ``_into_track_envelope``).  A failed TRACK period is retried once without time
synchronisation (ruckig's step-2 synchronisation fails on rare valid inputs); anything
still failing is answered by braking from the current state, which is continuous with the
last output, and counted in ``fallback_count``.  After such a fallback the hand is brought
to rest before tracking is tried again.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

from ruckig import ControlInterface, InputParameter, OutputParameter, Ruckig, Synchronization, Trajectory

from bridges.motion.limits import MotionLimits
from bridges.motion.stopping import stopping_bound
from bridges.motion.vec import ZERO3, Vec3, check_vec3

# Below this scale the velocity limit is treated as zero: ruckig's profiles degenerate
# numerically as max_velocity -> 0, and 0.1 % of 2 m/s is rest for any practical purpose.
MIN_V_SCALE = 1e-3

# Relative slack on the feasibility test of the hand-over to TRACK.  Ruckig's own
# trajectories sit exactly on their limits (v + a|a|/2j == vmax at the end of an
# acceleration phase); without slack, rounding would flip TRACK into SHED.
_REL_TOL = 1e-9

# SHED aims this far under the new limit so that, once it arrives, the hand-over test
# passes with room to spare rather than by rounding.
_SHED_MARGIN = 1e-6


class MotionState(NamedTuple):
    """Commanded hand state: position (m), velocity (m/s), acceleration (m/s^2), table frame."""

    p: Vec3
    v: Vec3
    a: Vec3


class SmootherMode(enum.Enum):
    TRACK = "track"
    SHED = "shed"
    BRAKE = "brake"
    FALLBACK = "fallback"


@dataclass(frozen=True, slots=True)
class StopEstimate:
    """A stop at the braking limits from a given state, as computed by ruckig.

    ``time_s`` is T_s, the duration of the stopping trajectory (s).  ``distance_m`` is
    B_s: the largest distance (m) from the starting point that the stopping trajectory
    reaches, bounded through ruckig's per-axis position extrema (the farthest corner of
    the trajectory's bounding box).  That is the quantity separation monitoring needs: it
    covers stops that curve or reverse on some axis, and for a stop along a straight line
    it equals the distance travelled.  ``stop_point`` is where the hand comes to rest.
    ``exact`` is False when ruckig failed and a closed-form upper bound was returned
    instead (``stop_point`` is then the starting point).
    """

    time_s: float
    distance_m: float
    stop_point: Vec3
    exact: bool


def _fallback_brake_axis(
    p: float, v: float, a: float, amax: float, jmax: float, dt: float
) -> tuple[float, float, float]:
    """One period of a jerk-limited stop of one axis, independent of ruckig.

    Follows the deceleration curve a*(v) = -sign(v) min(amax, sqrt(2 jmax |v|)), on which
    velocity and acceleration reach zero together, with the jerk clamped to +-jmax and
    the acceleration never pushed beyond max(|a|, amax).  Integrates exactly under the
    constant jerk of the period.  Snaps to rest once within one period of it.
    """
    if abs(v) <= jmax * dt * dt and abs(a) <= jmax * dt:
        # The last period: land on rest.  The implied jerk is at most |a|/dt <= jmax.
        return p + 0.5 * v * dt, 0.0, 0.0
    a_des = -math.copysign(min(amax, math.sqrt(2.0 * jmax * abs(v))), v)
    j = max(-jmax, min(jmax, (a_des - a) / dt))
    p_new = p + v * dt + a * dt * dt / 2.0 + j * dt**3 / 6.0
    v_new = v + a * dt + j * dt * dt / 2.0
    return p_new, v_new, a + j * dt


class Smoother:
    """Online ruckig smoother of the hand setpoint, 3 DoF (x, y, z), with braking.

    ``limits`` bounds every output; ``dt`` is the control period (s).  The hand starts at
    rest at the origin; call ``reset`` with the real starting state.
    """

    def __init__(self, limits: MotionLimits | None = None, dt: float = 0.001) -> None:
        if not (math.isfinite(dt) and 0.0 < dt <= 0.1):
            raise ValueError(f"dt must be in (0, 0.1] s, got {dt!r}")
        self._limits = limits if limits is not None else MotionLimits()
        self._dt = float(dt)
        self._otg = Ruckig(3, self._dt)
        self._inp = InputParameter(3)
        self._out = OutputParameter(3)
        # Offline instance for stopping estimates, so that they never disturb the online one.
        self._offline = Ruckig(3)
        self._stop_inp = InputParameter(3)
        self._stop_traj = Trajectory(3)
        self._configure_velocity(self._stop_inp, ZERO3)
        self._error_count = 0
        self._fallback_count = 0
        self._last_error: str | None = None
        self.reset(ZERO3)

    # ----------------------------------------------------------------- public API

    @property
    def limits(self) -> MotionLimits:
        return self._limits

    @property
    def dt(self) -> float:
        """Control period (s)."""
        return self._dt

    @property
    def state(self) -> MotionState:
        """Last commanded state (p m, v m/s, a m/s^2), table frame."""
        return MotionState(self._p, self._v, self._a)

    @property
    def mode(self) -> SmootherMode:
        """The mode the last period ran in."""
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

    def reset(self, p: Sequence[float], v: Sequence[float] = ZERO3, a: Sequence[float] = ZERO3) -> None:
        """Set the current state (p m, v m/s, a m/s^2), e.g. to the arm's measured pose.

        The state must lie within the hardware envelope, per axis |v| <= max_velocity,
        |a| <= brake_acceleration and v + a|a|/(2 brake_jerk) (where a brake lands the
        velocity while it ramps the acceleration away) within max_velocity, or the next
        output could not respect the limits; ValueError otherwise.
        """
        p3, v3, a3 = check_vec3("p", p), check_vec3("v", v), check_vec3("a", a)
        lim = self._limits
        for i, axis in enumerate("xyz"):
            vmax = lim.max_velocity[i] * (1.0 + _REL_TOL)
            if abs(v3[i]) > vmax:
                raise ValueError(f"v[{axis}] = {v3[i]!r} exceeds max_velocity {lim.max_velocity[i]!r}")
            if abs(a3[i]) > lim.brake_acceleration[i] * (1.0 + _REL_TOL):
                raise ValueError(f"a[{axis}] = {a3[i]!r} exceeds brake_acceleration {lim.brake_acceleration[i]!r}")
            if abs(v3[i] + a3[i] * abs(a3[i]) / (2.0 * lim.brake_jerk[i])) > vmax:
                raise ValueError(
                    f"v[{axis}] = {v3[i]!r} with a[{axis}] = {a3[i]!r} would overshoot max_velocity "
                    f"{lim.max_velocity[i]!r} before any brake could hold it"
                )
        self._p, self._v, self._a = p3, v3, a3
        self._write_state(self._inp)
        self._otg.reset()
        self._config: tuple | None = None  # what _inp is configured for; forces reconfiguration
        self._track_target: tuple | None = None  # target of the last successful TRACK period
        self._shed_key: tuple | None = None
        self._fault_brake = False
        self._mode = SmootherMode.TRACK

    def step(self, target_p: Sequence[float], target_v: Sequence[float] = ZERO3, v_scale: float = 1.0) -> MotionState:
        """Advance one period towards the target; return the new commanded state.

        ``target_p`` (m) and ``target_v`` (m/s) are the agent's latest hand setpoint;
        ``target_v`` is clipped per axis into the scaled velocity limit.  ``v_scale``
        scales the velocity limit and is clamped into [0, 1]; below MIN_V_SCALE the hand
        brakes to rest at the braking limits.  Non-finite inputs raise ValueError before
        anything changes (the caller should then ``brake()``).
        """
        tp = check_vec3("target_p", target_p)
        tv = check_vec3("target_v", target_v)
        s = float(v_scale)
        if not math.isfinite(s):
            raise ValueError(f"v_scale must be finite, got {v_scale!r}")
        s = min(max(s, 0.0), 1.0)
        if self._fault_brake:
            # After a ruckig failure: stop completely before trying to track again, so
            # that a target ruckig keeps refusing cannot make the hand alternate between
            # braking and shedding while it keeps moving.
            if not self._at_rest():
                return self._velocity_step(ZERO3, SmootherMode.BRAKE)
            self._fault_brake = False
        if s < MIN_V_SCALE:
            return self._velocity_step(ZERO3, SmootherMode.BRAKE)
        vmax = self._limits.scaled_velocity(s)
        if self._feasible(vmax):
            return self._track_step(tp, tv, s, vmax)
        return self._velocity_step(self._shed_target(s, vmax), SmootherMode.SHED)

    def brake(self) -> MotionState:
        """Advance one period of a stop to rest at the braking limits (protective/watchdog stop)."""
        return self._velocity_step(ZERO3, SmootherMode.BRAKE)

    def stopping(
        self, p: Sequence[float] | None = None, v: Sequence[float] | None = None, a: Sequence[float] | None = None
    ) -> StopEstimate:
        """Stop at the braking limits from the current state (or the given one), by ruckig.

        An offline ruckig calculation with the same settings ``brake()`` uses (velocity
        interface, target velocity 0, braking limits, no synchronisation: each axis stops
        as fast as it can), so the online brake follows exactly this trajectory.
        """
        p3 = self._p if p is None else check_vec3("p", p)
        v3 = self._v if v is None else check_vec3("v", v)
        a3 = self._a if a is None else check_vec3("a", a)
        inp = self._stop_inp
        # Planned from the origin and shifted: the velocity interface does not depend on
        # position, and ruckig 0.19.4's position_extrema for the velocity interface always
        # include 0 instead of the start position (checked against dense sampling), which
        # is right only when the start is the origin.
        inp.current_position = ZERO3
        inp.current_velocity = v3
        inp.current_acceleration = a3
        traj = self._stop_traj
        try:
            res = self._offline.calculate(inp, traj)
            failure = None if res >= 0 else f"stopping: ruckig returned {res!r}"
        except Exception as exc:  # noqa: BLE001 - any failure of the binding is a ruckig failure
            failure = f"stopping: {type(exc).__name__}: {exc}"
        if failure is not None:
            self._record_error(failure)
            return self._stopping_bound(p3, v3, a3)
        d2 = 0.0
        for bound in traj.position_extrema:
            reach = max(bound.max, -bound.min)
            d2 += reach * reach
        t = traj.duration
        end = traj.at_time(t)[0]
        return StopEstimate(t, math.sqrt(d2), (p3[0] + end[0], p3[1] + end[1], p3[2] + end[2]), True)

    # ----------------------------------------------------------------- internals

    def _write_state(self, inp: InputParameter) -> None:
        inp.current_position = self._p
        inp.current_velocity = self._v
        inp.current_acceleration = self._a

    def _configure_velocity(self, inp: InputParameter, target_v: Vec3) -> None:
        lim = self._limits
        inp.control_interface = ControlInterface.Velocity
        # No synchronisation: every axis brakes as hard as its own limits allow, which
        # minimises each axis' travel and therefore B_s.
        inp.synchronization = Synchronization.No
        inp.max_velocity = lim.max_velocity
        inp.max_acceleration = lim.brake_acceleration
        inp.max_jerk = lim.brake_jerk
        inp.target_velocity = target_v
        inp.target_acceleration = ZERO3

    def _configure_track(self, s: float, vmax: Vec3) -> None:
        inp = self._inp
        inp.control_interface = ControlInterface.Position
        inp.synchronization = Synchronization.Time
        inp.max_velocity = vmax
        inp.max_acceleration = self._limits.max_acceleration
        inp.max_jerk = self._limits.max_jerk
        inp.target_acceleration = ZERO3

    def _at_rest(self) -> bool:
        # ruckig's stops end within rounding of zero (1e-16), not always exactly on it.
        return max(abs(x) for x in self._v) <= 1e-9 and max(abs(x) for x in self._a) <= 1e-9

    def _feasible(self, vmax: Vec3) -> bool:
        """Whether the position interface can start from the current state within the normal limits.

        Needs |a| <= max_acceleration, |v| <= vmax and v + a|a|/(2 max_jerk) (where the
        velocity lands if the acceleration is ramped to zero at the normal jerk) within
        vmax, on every axis.
        """
        amax, jmax = self._limits.max_acceleration, self._limits.max_jerk
        for i in range(3):
            v, a, lim = self._v[i], self._a[i], vmax[i] * (1.0 + _REL_TOL) + 1e-12
            if abs(a) > amax[i] * (1.0 + _REL_TOL) + 1e-12:
                return False
            if abs(v) > lim or abs(v + a * abs(a) / (2.0 * jmax[i])) > lim:
                return False
        return True

    def _into_track_envelope(self, vmax: Vec3) -> None:
        """Hand ruckig a current state within the position interface's limits, as ruckig tests them.

        ``_feasible`` lets TRACK start from states outside the limits by rounding (ruckig's
        own trajectories end their acceleration phases exactly on v + a|a|/(2 max_jerk) =
        vmax, give or take an ulp).  Ruckig treats any excursion, however small, as a
        violation and prepends a brake profile; for an excursion of an ulp that brake is
        degenerate (it ends with the acceleration overshooting zero by the square root of
        the rounding error, the velocity still an ulp outside), and ruckig 0.19.4 then
        fails to plan from the brake's end on some targets: "error in step 1",
        synchronised or not, e.g. for a target velocity near the opposite limit (clipping
        the target velocity further inside does not help), or "error in step 2 ... for t
        sync".  So the velocity (and the acceleration) are moved onto the boundary here,
        by at most what ``_feasible`` tolerates (1e-9 relative): far below anything the
        arm can resolve, and the outputs stay continuous within the limits.  Evaluated
        the way ruckig tests it (v + a*a/(2j), strict comparison).  Leaves the input, and
        therefore ruckig's current trajectory, untouched when the state is inside.
        """
        amax, jmax = self._limits.max_acceleration, self._limits.max_jerk
        v3, a3 = list(self._v), list(self._a)
        for i in range(3):
            lim, v, a = vmax[i], v3[i], a3[i]
            a = max(-amax[i], min(amax[i], a))
            v = max(-lim, min(lim, v))
            j2 = 2.0 * jmax[i]
            if abs(v + a * abs(a) / j2) > lim:
                span = 2.0 * lim * (1.0 - 1e-12)
                if abs(a * abs(a) / j2) > span:
                    # Only at a small scaled limit: even from the far boundary the ramp to
                    # a = 0 would overshoot, so the acceleration gives the last bit.
                    a = math.copysign(math.sqrt(span * j2), a)
                    while abs(a * abs(a) / j2) > span:
                        a = math.nextafter(a, 0.0)
                drift = a * abs(a) / j2  # velocity gained while a is ramped to 0
                v = math.copysign(lim, drift) - drift
                while abs(v + drift) > lim:  # an ulp or two of rounding at most
                    v = math.nextafter(v, -drift)
            v3[i], a3[i] = v, a
        v_in, a_in = (v3[0], v3[1], v3[2]), (a3[0], a3[1], a3[2])
        if v_in != self._v or a_in != self._a:
            self._inp.current_velocity = v_in
            self._inp.current_acceleration = a_in

    def _shed_target(self, s: float, vmax: Vec3) -> Vec3:
        """Velocity to shed towards: where the hand is heading, scaled into the new limit.

        "Heading" is the velocity reached if the acceleration is ramped to zero at the
        braking jerk (v + a|a|/(2 brake_jerk)); scaling all axes by one factor keeps the
        direction of travel.  Frozen while the scale and the mode stay the same, so that
        ruckig follows one trajectory instead of re-planning every period.
        """
        key = (s, self._mode is SmootherMode.SHED)
        if self._shed_key == key:
            return self._shed_v
        jb = self._limits.brake_jerk
        heading = [self._v[i] + self._a[i] * abs(self._a[i]) / (2.0 * jb[i]) for i in range(3)]
        k = 1.0
        for i in range(3):
            if abs(heading[i]) > 0.0:
                k = min(k, vmax[i] * (1.0 - _SHED_MARGIN) / abs(heading[i]))
        self._shed_v = (heading[0] * k, heading[1] * k, heading[2] * k)
        self._shed_key = (s, True)
        return self._shed_v

    def _track_step(self, tp: Vec3, tv: Vec3, s: float, vmax: Vec3) -> MotionState:
        key = ("track", s)
        replan = self._config != key
        if replan:
            self._configure_track(s, vmax)
            self._config = key
        inp = self._inp
        # ruckig refuses a target velocity outside the limits; the setpoint's velocity is a
        # hint, the position is what must be reached.
        target = (
            tp,
            (
                max(-vmax[0], min(vmax[0], tv[0])),
                max(-vmax[1], min(vmax[1], tv[1])),
                max(-vmax[2], min(vmax[2], tv[2])),
            ),
        )
        inp.target_position, inp.target_velocity = target
        if replan or target != self._track_target:
            # ruckig plans afresh from the current state: hand it one within its limits.
            # (With an unchanged input it follows its current trajectory and never looks
            # at the state; changing the state then would only force needless re-plans.)
            self._into_track_envelope(vmax)
        self._track_target = None
        failure = self._update(self._limits.max_acceleration, self._limits.max_jerk)
        if failure is not None:
            # ruckig's time synchronisation is fragile mid-motion ("error in step 2 ...
            # for t sync"): on the edge states _into_track_envelope now moves inside, and
            # on states exactly on the limits at small scaled limits (synchronised
            # durations of minutes).  Without synchronisation every axis is still
            # time-optimal within its own limits, so retry that before stopping the hand
            # for a numerical hiccup.  Next period synchronises again.
            self._record_error(f"track: {failure}")
            self._inp.synchronization = Synchronization.No
            failure = self._update(self._limits.max_acceleration, self._limits.max_jerk)
            self._config = None
            if failure is not None:
                self._online_failure(f"track (unsynchronised): {failure}")
                return self._velocity_step(ZERO3, SmootherMode.BRAKE)
        self._track_target = target
        self._mode = SmootherMode.TRACK
        self._shed_key = None
        return self.state

    def _velocity_step(self, target_v: Vec3, mode: SmootherMode) -> MotionState:
        key = ("velocity", target_v)
        if self._config != key:
            self._configure_velocity(self._inp, target_v)
            self._config = key
        failure = self._update(self._limits.brake_acceleration, self._limits.brake_jerk)
        if failure is None:
            self._mode = mode
            if mode is not SmootherMode.SHED:
                self._shed_key = None
            return self.state
        self._online_failure(f"{mode.value}: {failure}")
        if target_v != ZERO3:
            return self._velocity_step(ZERO3, SmootherMode.BRAKE)
        return self._fallback_step()

    def _update(self, amax: Vec3, jmax: Vec3) -> str | None:
        """One online ruckig period from the current state; None on success, else why not.

        ``amax``/``jmax`` are the limits the active configuration uses; the output is
        checked against them before it is adopted (see ``_implausible``).
        """
        try:
            res = self._otg.update(self._inp, self._out)
            failure = None if res >= 0 else f"ruckig returned {res!r}"
        except Exception as exc:  # noqa: BLE001 - the binding raises RuckigError/ValueError; any failure brakes
            failure = f"{type(exc).__name__}: {exc}".strip()
        out = self._out
        if failure is None:
            p, v, a = out.new_position, out.new_velocity, out.new_acceleration
            new = ((p[0], p[1], p[2]), (v[0], v[1], v[2]), (a[0], a[1], a[2]))
            failure = self._implausible(new, amax, jmax)
        if failure is not None:
            # A failed calculation may already have overwritten out.trajectory while
            # ruckig still holds the previous input as current: an unchanged input next
            # period would then be served from that broken trajectory (seen with 0.19.4:
            # a 1.5 m/s jump).  reset() forces the next update to calculate afresh.
            self._otg.reset()
            self._config = None
            return failure
        out.pass_to_input(self._inp)
        self._p, self._v, self._a = new
        return None

    def _implausible(self, new: tuple[Vec3, Vec3, Vec3], amax: Vec3, jmax: Vec3) -> str | None:
        """Why ``new`` cannot follow the current state within one period, or None.

        Defence in depth against a ruckig result that claims success but is not a motion
        within the limits: |v'| <= max_velocity, |a'| <= max(|a|, amax), |a' - a| <= jmax dt,
        and v', p' within the trapezoid-rule error of integrating a piecewise-linear
        acceleration (jmax dt^2/4 on v, jmax dt^3/12 on p); 1e-6 relative slack plus a few
        ulps.
        """
        (p1, v1, a1), dt = new, self._dt
        vlim = self._limits.max_velocity
        slack = 1.0 + 1e-6
        for i in range(3):
            p0, v0, a0 = self._p[i], self._v[i], self._a[i]
            pn, vn, an = p1[i], v1[i], a1[i]
            j = jmax[i] * slack
            if not (abs(vn) <= vlim[i] * slack + 1e-9):  # also catches NaN
                return f"ruckig output velocity {vn!r} beyond the limit on axis {i}"
            if not (abs(an) <= max(abs(a0), amax[i]) * slack + 1e-9):
                return f"ruckig output acceleration {an!r} beyond the limit on axis {i}"
            if not (abs(an - a0) <= j * dt + 1e-9):
                return f"ruckig output jerk {(an - a0) / dt!r} beyond the limit on axis {i}"
            if not (abs(vn - v0 - 0.5 * dt * (a0 + an)) <= j * dt * dt * 0.25 + 1e-12):
                return f"ruckig output velocity step inconsistent on axis {i}"
            if not (
                abs(pn - p0 - 0.5 * dt * (v0 + vn)) <= j * dt * dt * dt / 12.0 + 1e-9 + 8e-16 * (abs(p0) + abs(pn))
            ):
                return f"ruckig output position step inconsistent on axis {i}"
        return None

    def _fallback_step(self) -> MotionState:
        lim, dt = self._limits, self._dt
        axes = [
            _fallback_brake_axis(self._p[i], self._v[i], self._a[i], lim.brake_acceleration[i], lim.brake_jerk[i], dt)
            for i in range(3)
        ]
        self._p = (axes[0][0], axes[1][0], axes[2][0])
        self._v = (axes[0][1], axes[1][1], axes[2][1])
        self._a = (axes[0][2], axes[1][2], axes[2][2])
        self._write_state(self._inp)
        self._config = None
        self._mode = SmootherMode.FALLBACK
        return self.state

    def _record_error(self, message: str) -> None:
        self._error_count += 1
        self._last_error = message

    def _online_failure(self, message: str) -> None:
        self._record_error(message)
        self._fallback_count += 1
        self._fault_brake = True

    def _stopping_bound(self, p: Vec3, v: Vec3, a: Vec3) -> StopEstimate:
        """Closed-form upper bounds on T_s and B_s (``stopping.stopping_bound``), for when ruckig
        cannot compute them."""
        lim = self._limits
        t_s, b_s = stopping_bound(v, a, lim.brake_acceleration, lim.brake_jerk)
        return StopEstimate(t_s, b_s, p, False)
