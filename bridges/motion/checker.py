"""An independent check of the published command stream (it shares no code with the
bridge's limiting): every command sample within the velocity, acceleration and jerk
limits, and the hand at rest whenever the human's hand is within the minimum distance.

It is fed what anyone on the network sees: ``bridge/<id>/command`` samples (with their
seq, one per control period) and ``tracker/<actor>/hand`` samples.  Jerk is the finite
difference of consecutive commanded accelerations over the control period; pairs with a
seq gap (a lost sample) are skipped, not guessed.

With joint-space smoothing (an arm driver) a command carries its joint command, and the
limits in force are the arm's joint limits, which the bridge's state announces
(``joint_limits``, :meth:`StreamChecker.joint_limits`): such a sample is checked per
joint (velocity, acceleration, jerk), not against the Cartesian limits its tool point's
motion was never planned within.  Until the joint limits are known its limits are not
checked (counted in ``unchecked``); the separation rule applies to every sample.

Pairing: a command is judged against the human sample that was current when the bridge
sent it (the newest whose sender stamp ``t`` is not later than the command's), not the
one this process happened to handle last.  A listener that falls behind on one stream
(the two arrive on different threads, and a loaded machine delays them unequally) would
otherwise pair a command of tens of ms ago with where the hand is now.  The stamps are
the senders' wall clocks: this holds where they share one (the demo, on one host).
"""

from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass, field

from bridges.motion.vec import Vec3


@dataclass
class StreamChecker:
    """Counts limit and separation violations in a command stream."""

    dt: float  # s, the bridge's control period
    v_max: Vec3  # m/s per axis
    a_max: Vec3  # m/s^2 per axis (the braking limits where they are higher)
    j_max: Vec3  # m/s^3 per axis (likewise)
    min_separation: float  # m, C + Z_d + Z_r: inside this the hand must be at rest
    rest_speed: float = 1e-3  # m/s
    rel_tol: float = 1e-3  # numerical slack of the limits (ruckig meets them to ~1e-9)
    samples: int = 0
    pairs: int = 0
    limit_violations: int = 0
    separation_violations: int = 0
    min_separation_seen: float = math.inf
    worst: dict[str, float] = field(default_factory=lambda: {"v": 0.0, "a": 0.0, "j": 0.0})
    unchecked: int = 0
    examples: list[tuple[int, float, float]] = field(default_factory=list)  # (seq, separation m, speed m/s), first 10
    _last: tuple[int, Vec3] | None = None
    _human: Vec3 | None = None
    _human_t: list[float] = field(default_factory=list)  # sender stamps (s), ascending
    _human_p: list[Vec3] = field(default_factory=list)
    _joint_limits: dict[str, tuple[float, float, float]] | None = None
    _last_joint: tuple[int, dict[str, float]] | None = None

    def joint_limits(self, limits: dict[str, tuple[float, float, float]]) -> None:
        """The arm's joint limits: per joint name (velocity rad/s, acceleration rad/s^2, jerk rad/s^3),
        the braking ones where higher."""
        self._joint_limits = {k: (float(v[0]), float(v[1]), float(v[2])) for k, v in limits.items()}

    def human(self, p: Vec3, t: float | None = None) -> None:
        """The latest human hand sample (m, table frame), ``t`` its sender's stamp (s)."""
        self._human = p
        if t is None or not math.isfinite(t) or (self._human_t and t < self._human_t[-1]):
            return  # unstamped, or out of order (a restarted tracker): judged by arrival only
        self._human_t.append(t)
        self._human_p.append(p)
        if len(self._human_t) > 4096:  # a few seconds of samples is all pairing needs
            del self._human_t[:2048], self._human_p[:2048]

    def _human_at(self, t: float | None) -> Vec3 | None:
        if t is None or not self._human_t:
            return self._human
        i = bisect_right(self._human_t, t)
        return self._human_p[i - 1] if i > 0 else None

    def command(self, seq: int, p: Vec3, v: Vec3, a: Vec3, joints: dict | None = None, t: float | None = None) -> None:
        """One published command sample; ``joints`` its joint command, per joint name
        (q rad, qd rad/s, qdd rad/s^2), if it has one; ``t`` its sender's stamp (s), to
        pair it with the human sample current then (module docstring)."""
        self.samples += 1
        if joints is not None:
            self._check_joints(seq, joints)
        else:
            self._check_cartesian(seq, v, a)
        h = self._human_at(t)
        if h is not None:
            sep = math.dist(p, h)
            self.min_separation_seen = min(self.min_separation_seen, sep)
            speed = math.sqrt(v[0] ** 2 + v[1] ** 2 + v[2] ** 2)
            if sep <= self.min_separation and speed > self.rest_speed:
                self.separation_violations += 1
                if len(self.examples) < 10:
                    self.examples.append((seq, round(sep, 4), round(speed, 4)))

    def _check_joints(self, seq: int, joints: dict) -> None:
        lim = self._joint_limits
        if lim is None or set(joints) != set(lim):
            self.unchecked += 1
            self._last_joint = None
            return
        bad = False
        qdd = {}
        for name, (v_max, a_max, _) in lim.items():
            _, qd, acc = joints[name]
            rv, ra = abs(qd) / v_max, abs(acc) / a_max
            self.worst["v"], self.worst["a"] = max(self.worst["v"], rv), max(self.worst["a"], ra)
            bad |= rv > 1 + self.rel_tol or ra > 1 + self.rel_tol
            qdd[name] = acc
        last = self._last_joint
        if last is not None and seq == last[0] + 1:
            self.pairs += 1
            for name, (_, _, j_max) in lim.items():
                rj = abs(qdd[name] - last[1][name]) / self.dt / j_max
                self.worst["j"] = max(self.worst["j"], rj)
                bad |= rj > 1 + self.rel_tol
        self._last_joint = (seq, qdd)
        if bad:
            self.limit_violations += 1

    def _check_cartesian(self, seq: int, v: Vec3, a: Vec3) -> None:
        bad = False
        for i in range(3):
            rv, ra = abs(v[i]) / self.v_max[i], abs(a[i]) / self.a_max[i]
            self.worst["v"], self.worst["a"] = max(self.worst["v"], rv), max(self.worst["a"], ra)
            bad |= rv > 1 + self.rel_tol or ra > 1 + self.rel_tol
        last = self._last
        if last is not None and seq == last[0] + 1:
            self.pairs += 1
            for i in range(3):
                rj = abs(a[i] - last[1][i]) / self.dt / self.j_max[i]
                self.worst["j"] = max(self.worst["j"], rj)
                bad |= rj > 1 + self.rel_tol
        self._last = (seq, a)
        if bad:
            self.limit_violations += 1
