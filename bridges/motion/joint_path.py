"""The setpoints' path in an arm's joint space, and how fast the arm goes along it.

``JointPath`` keeps the joint configurations of the recent setpoints (the driver's IK of
each, in order) as a polyline, and moves a reference point along it: the path parameter
sigma and its rate.  sigma is measured in seconds at the joints' speed limits: a segment
from q_a to q_b is max_i |q_b,i - q_a,i| / v_max,i long, the time its slowest joint needs
at full speed, so a rate of 1 puts the segment's limiting joint exactly at its limit and
every other joint under its own.  Each joint along the path then moves at

    qd_i   = d_i sigma'                    d_i = dq_i / dsigma, |d_i| <= v_max,i
    qdd_i  = d_i sigma'' + d_i' sigma'^2

and the reference keeps every joint within its acceleration limit by choosing sigma'':
the tangential part d_i sigma'' within ``ACC_SHARE`` of it, and at a vertex, where the
direction d turns, sigma'^2 |delta d_i| / ds within ``CORNER_SHARE`` of it (ds the
vertices' spacing, at least ``CORNER_BASE``).  A turn sharper than ``CUSP_COS`` (a
reversal: the setpoint turned back) is passed at ``CORNER_MIN``.  Ahead, the rate is no
more than a jerk-limited stop at the tangential limits allows before each corner's speed
and before the path's end (the newest setpoint), where it may arrive at the setpoint's
own rate.  One 1-DoF ruckig (velocity interface) moves the rate, so the reference itself
is jerk-limited in sigma.

The joints follow the reference point, not the newest setpoint: each takes its share of
the same path at the same time, so the tool stays on the setpoints' path instead of
bowing off it between two far configurations, and no joint waits at a goal for another
(docs/fidelity.md, "the setpoints' path in joint space").

Pure: no I/O; angles rad, rates rad/s, sigma s.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from ruckig import ControlInterface, InputParameter, OutputParameter, Ruckig

from bridges.motion.drivers.base import JointLimits
from bridges.motion.stopping import stop_from_speed, stoppable_speed

ACC_SHARE = 0.6
"""Share of each joint's acceleration limit the rate's own change (d sigma'') may use, ahead."""

CORNER_SHARE = 0.6
"""Share of each joint's acceleration limit a corner's turn (sigma'^2 |delta d| / ds) may use."""

ACC_MARGIN = 0.9
"""Share of each joint's acceleration limit the rate's change may use here and now (tangential and
turn together): the rest is the follower's room to pull the joints onto the path."""

CORNER_BASE = 0.005
"""Least spacing (s of sigma) a corner's turn is spread over: IK points closer than this would
read rounding as curvature."""

CUSP_COS = 0.5
"""A vertex whose directions (scaled by the speed limits) turn by more than 60 degrees is a
cusp, passed at ``CORNER_MIN``."""

CORNER_MIN = 0.02
"""The least rate (of 1) at a corner: a cusp is passed slowly, not stopped at (a rate that
only tends to 0 would never reach it)."""

WINDOW = 0.25
"""How far ahead (s of sigma) corners and the segments' limits are looked at: beyond a stop
from full rate at the lowest tangential limits of both arms."""

LAG_FREE = 0.03
LAG_SPAN = 0.05
"""The rate is scaled down linearly from 1 to 0 as the command's lag behind the reference (the
most any joint is off it, s at its speed limit) grows from ``LAG_FREE`` to ``LAG_FREE + LAG_SPAN``:
a command the limits hold back is waited for, not left behind."""

KEEP_BEHIND = 0.05
"""Path kept behind the reference (s of sigma) before it is dropped."""

_MIN_STEP = 1e-7  # s of sigma: a configuration this close to the last one is not a new vertex
_BIG = 1e9


class JointPath:
    """A polyline of joint configurations and a jerk-limited reference point moving along it.

    ``limits``: the arm's joint limits (``max_velocity`` sets sigma's metric,
    ``max_acceleration`` and ``max_jerk`` the rate's limits); ``dt``: the control period (s).
    """

    def __init__(self, limits: JointLimits, dt: float) -> None:
        self._vmax = tuple(limits.max_velocity)
        self._amax = tuple(limits.max_acceleration)
        self._jmax = tuple(limits.max_jerk)
        self._n = limits.dof
        self._otg = Ruckig(1, dt)
        self._inp = InputParameter(1)
        self._out = OutputParameter(1)
        self._inp.control_interface = ControlInterface.Velocity
        self._inp.target_acceleration = [0.0]
        self._dt = dt
        self.reset((0.0,) * self._n)

    def reset(self, q: Sequence[float]) -> None:
        """Start a new path at ``q`` (rad), the reference there at rest."""
        self._s: list[float] = [0.0]
        self._q: list[tuple[float, ...]] = [tuple(q)]
        self._d: list[tuple[float, ...]] = []  # direction of segment k (dq/dsigma)
        self._tan: list[tuple[float, float]] = []  # segment k's tangential (acceleration, jerk) limits
        self._corner: list[float] = [_BIG]  # the rate allowed at vertex k
        self._turn: list[tuple[float, ...] | None] = [None]  # d' at vertex k: the turn of d over its spacing
        self._k = 0  # the segment the reference is on
        self.sigma, self.rate, self._acc = 0.0, 0.0, 0.0
        self._stop_acc, self._stop_jerk = _BIG, _BIG
        self._otg.reset()

    @property
    def end(self) -> float:
        """The path's length (s of sigma): where its newest vertex lies."""
        return self._s[-1]

    @property
    def last(self) -> tuple[float, ...]:
        """The newest vertex (rad)."""
        return self._q[-1]

    def extend(self, q: Sequence[float], turn_back: bool = True) -> None:
        """Append the configuration ``q`` (rad) as the path's newest vertex (none if it is where the last one is).

        ``turn_back``: a cusp at the vertex before it means the setpoint turned back, so the path
        is cut where the reference can stop (``_cut_short``).  False for a point within one
        setpoint's way, where a cusp is the kinematics' (the elbow straightening at the edge
        of reach, say): it is passed at ``CORNER_MIN``, not cut, for a cut would join the
        reference to ``q`` in one straight joint-space line, whose tool path bows off the way."""
        q = tuple(q)
        qa, vm = self._q[-1], self._vmax
        ds = max(abs(b - a) / v for a, b, v in zip(qa, q, vm))
        if ds <= _MIN_STEP:
            return
        d = tuple((b - a) / ds for a, b in zip(qa, q))
        if turn_back and self._d and self._cusp(self._d[-1], d) and self._cut_short():
            self.extend(q)  # from where the reference can stop, not from the turned-back tail
            return
        am, jm = self._amax, self._jmax
        acc = min((ACC_SHARE * am[i] / abs(x) for i, x in enumerate(d) if abs(x) > 1e-9), default=_BIG)
        jerk = min((ACC_SHARE * jm[i] / abs(x) for i, x in enumerate(d) if abs(x) > 1e-9), default=_BIG)
        if self._d:  # the vertex between the last segment and this one is a corner
            base = max(0.5 * (self._s[-1] - self._s[-2] + ds), CORNER_BASE)
            turn = tuple((y - x) / base for x, y in zip(self._d[-1], d))
            self._turn[-1] = turn
            self._corner[-1] = CORNER_MIN if self._cusp(self._d[-1], d) else self._corner_rate(turn)
        self._s.append(self._s[-1] + ds)
        self._q.append(q)
        self._d.append(d)
        self._tan.append((acc, jerk))
        self._corner.append(_BIG)
        self._turn.append(None)

    def _cusp(self, da: tuple[float, ...], db: tuple[float, ...]) -> bool:
        """Whether the path turns from direction ``da`` to ``db`` by more than ``CUSP_COS`` allows."""
        vm = self._vmax
        na = math.sqrt(sum((x / v) ** 2 for x, v in zip(da, vm)))
        nb = math.sqrt(sum((x / v) ** 2 for x, v in zip(db, vm)))
        return na > 0.0 and nb > 0.0 and sum(x * y / (v * v) for x, y, v in zip(da, db, vm)) / (na * nb) < CUSP_COS

    def _cut_short(self) -> bool:
        """End the path where the reference can stop, if that is before its end: the setpoint
        turned back, and the path's tail beyond that point is no longer the way.  Whether it cut."""
        s = self._s
        cut = self.sigma + stop_from_speed(self.rate, self._stop_acc, self._stop_jerk)[1] + 1e-6
        if cut >= s[-1] - 1e-6:
            return False
        q_cut, _ = self.point(cut)
        k = self._k
        while k + 1 < len(s) and s[k + 1] <= cut:
            k += 1
        for xs in (self._s, self._q, self._corner, self._turn):
            del xs[k + 1 :]
        del self._d[k:]
        del self._tan[k:]
        self._corner[-1], self._turn[-1] = _BIG, None
        self.extend(q_cut)
        return True

    def _corner_rate(self, turn: tuple[float, ...]) -> float:
        """The rate at which the turn d' (rad per s^2 of sigma) takes ``CORNER_SHARE`` of some joint's acceleration."""
        worst = max(abs(t) / a for t, a in zip(turn, self._amax))
        return _BIG if worst == 0.0 else max(math.sqrt(CORNER_SHARE / worst), CORNER_MIN)

    def point(self, sigma: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """The configuration (rad) at ``sigma`` on the path (clamped to its ends) and the
        direction (rad per s of sigma) of the segment it lies on."""
        s, k = self._s, self._k
        if sigma < s[k]:
            k = 0
        while k + 1 < len(self._d) and s[k + 1] <= sigma:
            k += 1
        if not self._d:
            return self._q[0], (0.0,) * self._n
        f = min(max((sigma - s[k]) / (s[k + 1] - s[k]), 0.0), 1.0)
        qa, qb = self._q[k], self._q[k + 1]
        return tuple(a + f * (b - a) for a, b in zip(qa, qb)), self._d[k]

    def step(self, v_scale: float, end_rate: float, q_cmd: Sequence[float]) -> None:
        """Advance the reference one period: its rate at most ``v_scale`` (of the speed limits),
        arriving at the path's end at no more than ``end_rate``, and waiting for a command
        ``q_cmd`` (rad) that lags it (``LAG_FREE``)."""
        s, d, vm = self._s, self._d, self._vmax
        sigma = self.sigma
        while self._k + 1 < len(d) and s[self._k + 1] <= sigma:
            self._k += 1
        self._trim()
        k0 = self._k
        # The segments' tangential limits and the corners, over the window ahead.
        acc, jerk, allow = _BIG, _BIG, v_scale
        horizon = sigma + WINDOW
        k = k0
        while k < len(d) and s[k] <= horizon:
            a_k, j_k = self._tan[k]
            acc, jerk = min(acc, a_k), min(jerk, j_k)
            k += 1
        acc, jerk = min(acc, 1e3), min(jerk, 1e5)
        self._stop_acc, self._stop_jerk = acc, jerk
        k = k0 + 1
        while k < len(d) and s[k] <= horizon:
            c = self._corner[k]
            if c < allow:
                allow = min(allow, stoppable_speed(s[k] - sigma + stop_from_speed(c, acc, jerk)[1], acc, jerk))
            k += 1
        room = max(s[-1] - sigma, 0.0)
        allow = min(allow, stoppable_speed(room + stop_from_speed(min(end_rate, 1.0), acc, jerk)[1], acc, jerk))
        q_ref, d0 = self.point(sigma)
        lag = max(abs(a - b) / v for a, b, v in zip(q_ref, q_cmd, vm))
        allow *= min(1.0, max(0.0, 1.0 - (lag - LAG_FREE) / LAG_SPAN))
        lo, hi = self._accel_window(d0, acc)
        # The velocity interface towards the allowance: it follows a falling allowance with a lag
        # (each period it aims at zero acceleration), so a corner is passed up to about 1.45 times
        # its rate (measured in tests/test_joint_path.py); the shares above leave room for that.
        inp = self._inp
        inp.current_position = [sigma]
        inp.current_velocity = [self.rate]
        inp.current_acceleration = [min(max(self._acc, lo), hi)]
        inp.target_velocity = [allow]
        inp.max_acceleration = [hi]
        inp.min_acceleration = [lo]
        inp.max_jerk = [jerk]
        ok = self._update()
        if ok:
            out = self._out
            self.sigma, self.rate, self._acc = out.new_position[0], out.new_velocity[0], out.new_acceleration[0]
            if self.rate < 0.0:
                # A falling allowance that the jerk limit cannot follow down to rest would take the
                # rate below it, backwards along the path: held at rest instead.
                self.sigma, self.rate, self._acc = max(self.sigma, sigma), 0.0, 0.0
                self._otg.reset()
        else:
            self._otg.reset()
            self.rate, self._acc = min(self.rate, allow), 0.0
            self.sigma += self.rate * self._dt
        if self.sigma >= s[-1]:
            self.sigma, self.rate = s[-1], min(self.rate, end_rate)

    def _update(self) -> bool:
        try:
            return self._otg.update(self._inp, self._out) >= 0
        except Exception:  # noqa: BLE001 - any failure of the binding: the caller holds the rate instead
            return False

    def _accel_window(self, d0: tuple[float, ...], acc: float) -> tuple[float, float]:
        """The range of sigma'' (s/s^2) that keeps every joint within ``amax`` here at the current rate:
        |d_i sigma'' + d_i' sigma'^2| <= ACC_MARGIN amax_i, d' the next vertex's turn."""
        am, k = self._amax, self._k + 1
        dd = self._turn[k] if k < len(self._turn) else None  # a one-point path has no segment
        r2 = self.rate * self.rate
        lo, hi = -_BIG, _BIG
        for i, x in enumerate(d0):
            if abs(x) > 1e-6:
                c = dd[i] * r2 if dd is not None else 0.0
                b1, b2 = (ACC_MARGIN * am[i] - c) / x, (-ACC_MARGIN * am[i] - c) / x
                lo, hi = max(lo, min(b1, b2)), min(hi, max(b1, b2))
        return max(min(lo, -acc), -1e3), min(max(hi, 0.05 * acc), 1e3)

    def _trim(self) -> None:
        """Drop what lies more than ``KEEP_BEHIND`` behind the reference (in batches: list heads are costly)."""
        s = self._s
        cut = self._k
        while cut > 0 and s[cut] > self.sigma - KEEP_BEHIND:
            cut -= 1
        if cut >= 32:
            for xs in (self._s, self._q, self._d, self._tan, self._corner, self._turn):
                del xs[:cut]
            self._k -= cut
