"""Cartesian motion limits of the agent's hand (tool point), table frame, per axis x, y, z.

Two sets of limits:

* normal limits (``max_velocity``, ``max_acceleration``, ``max_jerk``) bound every
  trajectory the smoother produces while it follows the agent's setpoints;
* braking limits (``brake_acceleration``, ``brake_jerk``) bound the protective and
  watchdog stops, and the shedding of speed after the velocity limit was lowered.

Braking limits may be higher than the normal ones (a stop is allowed to be harder than
ordinary motion) but never lower: a stop can begin from any state that normal motion
reaches, and a brake weaker than that state would have to overshoot its own limits. They
are the outer envelope a limit checker must allow; nothing the smoother outputs exceeds
them.

Defaults, and why.  A human-like reach of D = 0.4 m in T = 0.5 s along a minimum-jerk
profile peaks at v = 1.875 D/T = 1.5 m/s, a = 5.77 D/T^2 = 9.2 m/s^2 and
j = 60 D/T^3 = 192 m/s^3.  The x/y defaults (2.0 m/s, 15 m/s^2, 300 m/s^3) leave 30-60 %
headroom over that, so the smoother follows a human-like setpoint stream without visible
lag; z (vertical: lifting and placing) gets smaller limits, 1.2 m/s, 10 m/s^2,
200 m/s^3.  The braking defaults (25 / 18 m/s^2, 600 / 400 m/s^3) stop the hand from
2 m/s in 0.12 s over 0.12 m.  They suit the MuJoCo arm; for a real arm they must be no
more than the arm and driver can actually execute at the tool point (ISO 10218-1
stopping data), or the stops the monitor relies on are fiction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from bridges.motion.vec import Vec3
from papac_net.config import check_params, param


@dataclass(frozen=True, slots=True)
class MotionLimits:
    """Per-axis (x, y, z) limits of the hand in the table frame; validated on construction
    (ConfigError, a ValueError, names the field and the axis)."""

    max_velocity: Vec3 = param(
        (2.0, 2.0, 1.2), "m/s", "design", "positive", "normal velocity limit per axis (scaled by v_scale)", axes="xyz"
    )
    max_acceleration: Vec3 = param(
        (15.0, 15.0, 10.0), "m/s^2", "design", "positive", "normal acceleration limit per axis", axes="xyz"
    )
    max_jerk: Vec3 = param(
        (300.0, 300.0, 200.0), "m/s^3", "design", "positive", "normal jerk limit per axis", axes="xyz"
    )
    # Braking limits are never below the normal ones: a stop has to be able to begin from
    # any state normal motion reaches.
    brake_acceleration: Vec3 = param(
        (25.0, 25.0, 18.0),
        "m/s^2",
        "arm stopping data",
        "positive & >= max_acceleration",
        "deceleration limit of protective stops and speed shedding",
        axes="xyz",
    )
    brake_jerk: Vec3 = param(
        (600.0, 600.0, 400.0),
        "m/s^3",
        "arm stopping data",
        "positive & >= max_jerk",
        "jerk limit of protective stops and speed shedding",
        axes="xyz",
    )

    def __post_init__(self) -> None:
        check_params(self)

    def scaled_velocity(self, v_scale: float) -> Vec3:
        """The velocity limit (m/s, per axis) after scaling by ``v_scale`` in [0, 1]."""
        vx, vy, vz = self.max_velocity
        return (vx * v_scale, vy * v_scale, vz * v_scale)

    @property
    def max_speed(self) -> float:
        """Largest hand speed (m/s, Euclidean) the per-axis velocity limits allow."""
        return math.sqrt(sum(v * v for v in self.max_velocity))
