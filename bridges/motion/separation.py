"""Speed and separation monitoring (after ISO/TS 15066) between the agent's hand and the human's hand.

Pure: no I/O, no clocks.  ``SeparationMonitor.step`` is called once per control period
with the commanded robot hand state, the latest human hand sample and the stopping time
and distance ruckig computed for the current robot state (``Smoother.stopping``); it
returns a decision for that period.  Positions are metres in the table frame,
velocities m/s, times seconds.

Protective separation distance::

    S_p = v_h (T_r + T_s) + v_r T_r + B_s + C + Z_d + Z_r

    v_h  approach speed of the human hand towards the robot hand (>= 0): the component
         of the filtered tracker velocity along the line of centres; the configured
         conservative speed when the sample is stale or the velocity is unknown
    v_r  speed of the commanded robot hand towards the human hand (>= 0)
    T_r  reaction time = system_reaction_time_s + tracker age + loop_period_s
    T_s  stopping time, B_s stopping distance: ruckig, at the braking limits, from the
         current commanded state
    C    intrusion distance; Z_d, Z_r position uncertainty of human and robot (config)

States: TRACKING (v_scale 1), SLOWED (separation within ``slow_band_m`` above S_p,
left only beyond ``slow_band_m + slow_hysteresis_m``; v_scale in [0, 1]),
PROTECTIVE_STOP (separation below S_p; v_scale 0, the bridge brakes at the braking
limits).  The stop is held until the separation has exceeded
S_p + ``resume_margin_m`` for ``resume_hold_s`` without interruption.  See
docs/safety.md for the derivation of the slowed-band scale.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass

from bridges.motion.limits import MotionLimits
from bridges.motion.stopping import speed_for_budget
from bridges.motion.vec import Vec3, check_vec3, finite_vec3
from papac_net.config import check_params, param

# ISO 13855: approach speed of hand/arm (K = 2000 mm/s), and of the walking body
# (1600 mm/s), the lowest speed that standard allows one to assume.
ISO13855_HAND_SPEED = 2.0
ISO13855_WALKING_SPEED = 1.6


class SsmState(enum.Enum):
    TRACKING = "tracking"
    SLOWED = "slowed"
    PROTECTIVE_STOP = "protective_stop"


@dataclass(frozen=True, slots=True)
class SeparationConfig:
    """Parameters of the separation monitor; validated on construction (ConfigError, a ValueError, names the field)."""

    loop_period_s: float = param(
        0.001, "s", "bridge", "positive", "control period; the monitor is stepped once per period"
    )
    system_reaction_time_s: float = param(
        0.05,
        "s",
        "measured, deployment",
        "nonneg",
        "reaction of everything after the monitor's decision: driver, bus, arm controller",
    )
    intrusion_distance_m: float = param(
        0.10, "m", "ISO 13855 / tracker", "nonneg", "C: how far the hand reaches beyond its tracked point (fingers)"
    )
    human_uncertainty_m: float = param(
        0.02, "m", "tracker accuracy (optical/VR trackers: ~1 cm)", "nonneg", "Z_d: human hand position uncertainty"
    )
    robot_uncertainty_m: float = param(
        0.02,
        "m",
        "driver tracking error (sim arm p99 0.2 mm; real arms: calibration)",
        "nonneg",
        "Z_r: commanded vs actual tool point, plus calibration",
    )
    assumed_human_speed_mps: float = param(
        ISO13855_HAND_SPEED,
        "m/s",
        "ISO 13855",
        f">= {ISO13855_WALKING_SPEED}",
        "v_h when the tracker's velocity is stale or unknown; ISO 13855 allows no less",
    )
    stale_after_s: float = param(
        0.1, "s", "design", "positive & <= max_tracker_age_s", "tracker age beyond which its velocity is not trusted"
    )
    max_tracker_age_s: float = param(0.5, "s", "design", "positive", "tracker age beyond which the monitor stops")
    slow_band_m: float = param(
        0.08,
        "m",
        "design: availability, not safety; the agent keeps its own margin (docs/safety.md)",
        "positive",
        "width of the slowed band above S_p",
    )
    slow_hysteresis_m: float = param(
        0.03, "m", "design", "nonneg", "SLOWED ends only at separation >= S_p + band + this"
    )
    resume_margin_m: float = param(
        0.03,
        "m",
        "design: small, or a hand stopped near a still human never resumes",
        "nonneg",
        "resume needs separation >= S_p + this",
    )
    resume_hold_s: float = param(0.3, "s", "design", "nonneg", "... held without interruption this long")

    def __post_init__(self) -> None:
        check_params(self)


@dataclass(frozen=True, slots=True)
class SsmDecision:
    """The monitor's verdict for one period.

    ``separation_m`` and ``protective_distance_m`` (S_p) are NaN when no human sample was
    usable; ``human_speed_mps`` (v_h), ``robot_speed_mps`` (v_r) and ``reaction_time_s``
    (T_r) are the terms that went into S_p.
    """

    state: SsmState
    v_scale: float
    separation_m: float
    protective_distance_m: float
    human_speed_mps: float
    robot_speed_mps: float
    reaction_time_s: float
    human_speed_assumed: bool
    reason: str


def protective_separation(
    v_h: float, v_r: float, t_r: float, t_s: float, b_s: float, c: float, z_d: float, z_r: float
) -> float:
    """S_p = v_h (T_r + T_s) + v_r T_r + B_s + C + Z_d + Z_r, in metres (speeds m/s, times s)."""
    return v_h * (t_r + t_s) + v_r * t_r + b_s + c + z_d + z_r


@dataclass(frozen=True, slots=True)
class _FilterParams:
    """HumanVelocityFilter's constructor arguments, checked like every other parameter."""

    cutoff_hz: float = param(8.0, "Hz", "design", "positive", "low-pass cutoff")
    max_gap_s: float = param(0.25, "s", "design", "positive", "a longer gap restarts the track")
    min_dt_s: float = param(0.002, "s", "design", "positive & < max_gap_s", "shorter steps are ignored")

    def __post_init__(self) -> None:
        check_params(self, "HumanVelocityFilter")


class HumanVelocityFilter:
    """Velocity of the human hand (m/s, table frame) from timestamped tracker positions.

    First-order low-pass (cutoff ``cutoff_hz``) of finite differences, discretised per
    sample with the actual interval, so irregular sample times are handled exactly:
    alpha = 1 - exp(-2 pi f_c dt).  A sample whose timestamp does not advance by at least
    ``min_dt_s`` (a repeat, an out-of-order or a near-duplicate sample) is ignored: the next
    difference then spans the longer baseline.  After a gap longer than ``max_gap_s`` the
    track restarts: the velocity is unknown (None) until the next sample, and the first
    difference initialises the filter directly, so that a hand already moving is not
    seen ramping up from zero.  The lag of the low-pass, 1/(2 pi f_c) (20 ms at 8 Hz), is
    a bias towards the past velocity; see docs/safety.md.
    """

    def __init__(self, cutoff_hz: float = 8.0, max_gap_s: float = 0.25, min_dt_s: float = 0.002) -> None:
        p = _FilterParams(cutoff_hz, max_gap_s, min_dt_s)
        self._omega = 2.0 * math.pi * p.cutoff_hz
        self._max_gap = p.max_gap_s
        self._min_dt = p.min_dt_s
        self.reset()

    def reset(self) -> None:
        self._t: float | None = None
        self._p: Vec3 | None = None
        self._v: Vec3 | None = None

    @property
    def velocity(self) -> Vec3 | None:
        """Filtered velocity (m/s), or None while unknown."""
        return self._v

    @property
    def last_time(self) -> float | None:
        """Timestamp (s) of the last accepted sample."""
        return self._t

    def update(self, t_s: float, p: Sequence[float]) -> Vec3 | None:
        """Feed one sample: capture time ``t_s`` (s) and position ``p`` (m); returns the velocity.

        Non-finite input raises ValueError and leaves the filter unchanged.
        """
        t = float(t_s)
        p3 = check_vec3("p", p)
        if not math.isfinite(t):
            raise ValueError(f"t_s must be finite, got {t_s!r}")
        if self._t is None or self._p is None or t - self._t > self._max_gap:
            self._t, self._p, self._v = t, p3, None
            return None
        dt = t - self._t
        if dt < self._min_dt:
            return self._v
        raw = ((p3[0] - self._p[0]) / dt, (p3[1] - self._p[1]) / dt, (p3[2] - self._p[2]) / dt)
        if self._v is None:
            self._v = raw
        else:
            alpha = 1.0 - math.exp(-self._omega * dt)
            v = self._v
            self._v = (v[0] + alpha * (raw[0] - v[0]), v[1] + alpha * (raw[1] - v[1]), v[2] + alpha * (raw[2] - v[2]))
        self._t, self._p = t, p3
        return self._v


class SeparationMonitor:
    """Speed and separation monitor; step it exactly once per control period.

    ``limits`` are the robot hand's motion limits; the slowed band uses the weakest
    axis' braking limits and the largest hand speed to turn an allowed speed into a
    velocity scale.
    """

    def __init__(self, config: SeparationConfig | None = None, limits: MotionLimits | None = None) -> None:
        self._cfg = config if config is not None else SeparationConfig()
        lim = limits if limits is not None else MotionLimits()
        self._brake_a = min(lim.brake_acceleration)
        self._brake_j = min(lim.brake_jerk)
        self._max_speed = lim.max_speed
        self.reset()

    @property
    def config(self) -> SeparationConfig:
        return self._cfg

    @property
    def state(self) -> SsmState:
        return self._state

    def reset(self, start_stopped: bool = True) -> None:
        """Forget the history.  By default start in PROTECTIVE_STOP, so that motion begins only
        after the resume condition has held; ``start_stopped=False`` starts in TRACKING (the
        first step then decides from the separation alone)."""
        self._state = SsmState.PROTECTIVE_STOP if start_stopped else SsmState.TRACKING
        self._clear_s = 0.0

    def reaction_time(self, tracker_age_s: float) -> float:
        """T_r (s) = system reaction time + tracker age + one loop period."""
        c = self._cfg
        return c.system_reaction_time_s + tracker_age_s + c.loop_period_s

    def slowed_scale(self, separation_m: float, margin_m: float, v_h: float, t_r: float, toward: float = 1.0) -> float:
        """v_scale in the slowed band (docs/safety.md, "Slowed band").

        S_p as a function of the robot's speed u is S_h + R(u), with S_h = v_h T_r + C +
        Z_d + Z_r and R(u) = u k T_r + v_h T(u) + B(u) (T, B: stop from speed u at the
        weakest braking limits; k = ``toward`` in [0, 1], the share of the robot's motion
        that approaches the human, 1 when unknown).  The robot may use the fraction
        phi = margin / min(band, room) of its room = separation - S_h: the largest u with
        R(u) <= phi room gives v_scale = u / max_speed.
        """
        c = self._cfg
        s_h = v_h * t_r + c.intrusion_distance_m + c.human_uncertainty_m + c.robot_uncertainty_m
        room = separation_m - s_h
        if room <= 0.0:
            return 0.0
        # margin / band, but never less than margin / room: close to a still hand the
        # whole room is smaller than the band, and margin / band alone would leave the
        # robot crawling (0.1 m/s past a resting hand 0.18 m away, with C + Z = 0.14 m).
        phi = min(max(margin_m / min(c.slow_band_m, room), 0.0), 1.0)
        budget = phi * room
        if budget <= 0.0:
            return 0.0
        u = self._speed_for_budget(budget, v_h, t_r * min(max(toward, 0.0), 1.0))
        return min(1.0, u / self._max_speed)

    def _speed_for_budget(self, budget: float, v_h: float, t_r: float) -> float:
        """Largest u >= 0 with R(u) = u T_r + v_h T(u) + B(u) <= budget, at the weakest braking limits."""
        return speed_for_budget(budget, v_h, t_r, self._brake_a, self._brake_j)

    def step(
        self,
        robot_p: Sequence[float],
        robot_v: Sequence[float],
        human_p: Sequence[float] | None,
        human_v: Sequence[float] | None,
        tracker_age_s: float,
        stop_time_s: float,
        stop_distance_m: float,
        heading: Sequence[float] | None = None,
    ) -> SsmDecision:
        """Decide one period.

        ``robot_p`` (m), ``robot_v`` (m/s): commanded hand state.  ``human_p`` (m): the
        latest human hand sample, None if there is none; ``human_v`` (m/s): its filtered
        velocity, None if unknown; ``tracker_age_s``: now minus that sample's capture time.
        ``stop_time_s`` (T_s) and ``stop_distance_m`` (B_s): ruckig's stop from the current
        commanded state.  ``heading``: where the robot hand is being steered (any length;
        None or zero: unknown), for the slowed band only (``slowed_scale``'s ``toward``).
        Invalid input (non-finite, no human, tracker too old) gives a protective stop,
        never an exception.
        """
        c = self._cfg
        r_p, r_v, h_p = finite_vec3(robot_p), finite_vec3(robot_v), finite_vec3(human_p)
        h_v = finite_vec3(human_v)
        age = float(tracker_age_s)
        t_s, b_s = float(stop_time_s), float(stop_distance_m)
        if r_p is None or r_v is None or not (math.isfinite(t_s) and math.isfinite(b_s)) or t_s < 0 or b_s < 0:
            return self._stop("invalid robot state or stopping estimate")
        if h_p is None:
            return self._stop("no human hand sample")
        if not math.isfinite(age) or age > c.max_tracker_age_s:
            return self._stop(f"tracker age {age!r} s beyond {c.max_tracker_age_s} s")
        # A negative age is a clock disagreement; the sample cannot be younger than now.
        age = max(age, 0.0)

        dx, dy, dz = h_p[0] - r_p[0], h_p[1] - r_p[1], h_p[2] - r_p[2]
        sep = math.sqrt(dx * dx + dy * dy + dz * dz)
        if sep > 1e-9:
            nx, ny, nz = dx / sep, dy / sep, dz / sep
            v_r = max(0.0, r_v[0] * nx + r_v[1] * ny + r_v[2] * nz)
        else:  # coincident: no direction; every motion counts as approach
            nx = ny = nz = 0.0
            v_r = math.sqrt(r_v[0] ** 2 + r_v[1] ** 2 + r_v[2] ** 2)
        assumed = h_v is None or age > c.stale_after_s
        if assumed:
            v_h = c.assumed_human_speed_mps
        elif sep > 1e-9:
            v_h = max(0.0, -(h_v[0] * nx + h_v[1] * ny + h_v[2] * nz))
        else:
            v_h = math.sqrt(h_v[0] ** 2 + h_v[1] ** 2 + h_v[2] ** 2)
        t_r = self.reaction_time(age)
        s_p = protective_separation(
            v_h, v_r, t_r, t_s, b_s, c.intrusion_distance_m, c.human_uncertainty_m, c.robot_uncertainty_m
        )
        margin = sep - s_p

        def decide(state: SsmState, v_scale: float, reason: str) -> SsmDecision:
            self._state = state
            return SsmDecision(state, v_scale, sep, s_p, v_h, v_r, t_r, assumed, reason)

        if self._state is SsmState.PROTECTIVE_STOP:
            if margin >= c.resume_margin_m:
                self._clear_s += c.loop_period_s
            else:
                self._clear_s = 0.0
            # Compare with half a period of slack so that accumulated rounding of the
            # period sum cannot add an extra period to the hold.
            if self._clear_s < c.resume_hold_s - 0.5 * c.loop_period_s:
                return decide(SsmState.PROTECTIVE_STOP, 0.0, "holding: waiting for a clear separation")
        if margin < 0.0:
            self._clear_s = 0.0
            return decide(SsmState.PROTECTIVE_STOP, 0.0, "separation below S_p")
        # Hysteresis on leaving SLOWED: at the top of the band the allowed speed is usually
        # below full speed, so without it the state would flip every few periods while the
        # speed regulates itself to the band's edge.
        slow_until = c.slow_band_m + (c.slow_hysteresis_m if self._state is SsmState.SLOWED else 0.0)
        if margin < slow_until:
            toward = 1.0
            hd = finite_vec3(heading)
            if hd is not None and sep > 1e-9:
                norm = math.sqrt(hd[0] ** 2 + hd[1] ** 2 + hd[2] ** 2)
                if norm > 1e-9:
                    toward = max(0.0, (hd[0] * nx + hd[1] * ny + hd[2] * nz) / norm)
            return decide(
                SsmState.SLOWED, self.slowed_scale(sep, margin, v_h, t_r, toward), "separation within the slowed band"
            )
        return decide(SsmState.TRACKING, 1.0, "clear")

    def _stop(self, reason: str) -> SsmDecision:
        self._state = SsmState.PROTECTIVE_STOP
        self._clear_s = 0.0
        nan = math.nan
        return SsmDecision(SsmState.PROTECTIVE_STOP, 0.0, nan, nan, nan, nan, nan, True, reason)
