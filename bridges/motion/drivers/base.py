"""The interface every arm driver of the motion bridge implements.

The bridge owns the clock.  Once per control period it hands the driver one Cartesian
setpoint of the tool point and reads back where the tool point is:

    driver.start()
    try:
        while running:                      # every driver.period_s seconds
            driver.command(p, v, a)         # setpoint for the end of this period
            x = driver.actual()             # measured tool point
    finally:
        driver.stop()

Frame: the table frame (metres): x along the table's length with the origin at its
centre, y across (0 at side A's edge, 0.836 at side B's), z up from the table top.  A
driver converts to and from its robot's base frame itself, so the bridge never sees one.
The tool's orientation is the driver's business (the agent only has a hand position);
the drivers here keep the tool pointing down.

Contract:

* ``command`` returns promptly (well under ``period_s``) and never sleeps: pacing is
  the caller's.  A simulated driver advances its simulation by exactly one period per
  call, so it runs in real time when the caller does, and faster in tests.
* ``command`` raises ``ValueError`` for a malformed setpoint (not three finite
  numbers) and leaves the driver's state unchanged; it raises ``DriverError`` when the
  arm cannot take commands (not started, stopped, faulted, connection lost).
* A setpoint the arm cannot reach is not an error: the driver does its best (nearest
  reachable point, within its joint and speed limits) and ``actual`` shows the result.
* ``stop`` is idempotent and safe to call from a ``finally`` even after a failed
  ``start``.
* ``keep_out`` describes where the tool point cannot go near the arm's own body (its
  base), or is None.  The bridge publishes it and the agent steers round it
  (papac_net/model/keepout.py); it is the arm's shape, so it is the driver's to know.

See docs/drivers.md for how a real arm (UR RTDE, Franka) fits behind this.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

from bridges.motion.vec import Vec3, check_vec3
from papac_net.model.keepout import KeepOut

__all__ = [
    "Driver",
    "DriverError",
    "JointDriver",
    "JointLimits",
    "Vec3",
    "check_vec3",
]  # check_vec3: for drivers to validate a setpoint


class DriverError(RuntimeError):
    """The arm cannot take commands: not started, stopped, faulted or disconnected."""


@runtime_checkable
class Driver(Protocol):
    """An arm that follows a Cartesian tool-point setpoint in the table frame."""

    name: str
    """Short human-readable identifier, e.g. ``"sim_arm:A"`` or ``"ur_rtde:192.168.1.10"``."""

    period_s: float
    """Control period (s) the driver expects ``command`` at; the bridge loops at this rate."""

    keep_out: KeepOut | None
    """The zone round the arm's base the tool point should be steered round (table frame), or None."""

    def start(self) -> None:
        """Connect and make the arm ready to follow commands (blocking, may take seconds).

        After ``start`` the arm holds its current pose until the first ``command``.
        """
        ...

    def command(self, p: Sequence[float], v: Sequence[float], a: Sequence[float]) -> None:
        """Send one setpoint: where the tool point should be at the end of this period.

        ``p`` position (m), ``v`` velocity (m/s), ``a`` acceleration (m/s^2) of the tool
        point, table frame, each three finite numbers.  ``v`` and ``a`` are the
        derivatives of the same smooth trajectory ``p`` comes from (the bridge's ruckig
        output); drivers whose robot takes only positions may ignore them.
        Called once per ``period_s``.
        """
        ...

    def actual(self) -> Vec3:
        """Measured tool-point position (m, table frame), the latest the arm reported."""
        ...

    def stop(self) -> None:
        """Bring the arm to rest and release it (idempotent)."""
        ...


@dataclass(frozen=True, slots=True)
class JointLimits:
    """Per-joint limits of an arm, in joint order (rad, rad/s, rad/s^2, rad/s^3).

    ``lower``/``upper``: position range the bridge keeps its joint targets in.
    ``max_velocity``, ``max_acceleration``, ``max_jerk``: the normal limits of every joint
    trajectory the bridge commands.  ``brake_acceleration``, ``brake_jerk``: the limits of
    its stops (protective, watchdog, speed shedding); never below the normal ones.
    ``reach``: for each joint, an upper bound (m) on the distance from its axis to the
    tool point in any configuration (the sum of the link lengths beyond it); the bridge
    bounds how far the tool point moves between samples of a stop with it.
    """

    lower: tuple[float, ...]
    upper: tuple[float, ...]
    max_velocity: tuple[float, ...]
    max_acceleration: tuple[float, ...]
    max_jerk: tuple[float, ...]
    brake_acceleration: tuple[float, ...]
    brake_jerk: tuple[float, ...]
    reach: tuple[float, ...]

    def __post_init__(self) -> None:
        n = len(self.lower)
        for name in self.__dataclass_fields__:
            values = getattr(self, name)
            if len(values) != n or not all(math.isfinite(x) for x in values):
                raise ValueError(f"JointLimits.{name}: expected {n} finite numbers, got {values!r}")
        for i in range(n):
            if not self.lower[i] < self.upper[i]:
                raise ValueError(f"JointLimits: joint {i}: lower {self.lower[i]} must be < upper {self.upper[i]}")
            for name in ("max_velocity", "max_acceleration", "max_jerk", "reach"):
                if not getattr(self, name)[i] > 0.0:
                    raise ValueError(f"JointLimits.{name}[{i}] must be > 0, got {getattr(self, name)[i]}")
            if self.brake_acceleration[i] < self.max_acceleration[i] or self.brake_jerk[i] < self.max_jerk[i]:
                raise ValueError(f"JointLimits: joint {i}: braking limits must be >= the normal ones")

    @property
    def dof(self) -> int:
        """Number of joints."""
        return len(self.lower)


@runtime_checkable
class JointDriver(Driver, Protocol):
    """A driver that also takes joint-space commands: the optional capability of an arm.

    A driver with these members gets joint-space smoothing from the bridge: each
    Cartesian setpoint goes through ``ik`` to a joint target, ruckig plans the joints
    within ``joint_limits``, and ``command_joints`` receives the result; the tool point
    the bridge publishes and monitors is ``fk`` of the commanded joints.  A driver
    without them (a Cartesian-only plug-in, the avatar) keeps Cartesian smoothing and
    ``command``.  Joint angles are rad, in the order of ``joint_names``; positions are
    metres in the table frame.
    """

    joint_names: tuple[str, ...]
    """Joint names, in the order of every joint vector."""

    joint_limits: JointLimits
    """The joint limits the bridge plans within (data sheet values, see docs/drivers.md)."""

    def joints(self) -> tuple[float, ...]:
        """Measured joint positions (rad)."""
        ...

    def ik(self, p: Sequence[float], near_q: Sequence[float]) -> tuple[float, ...]:
        """Joint positions (rad) putting the tool point at ``p`` (m, table frame), within the
        joint limits and continuous with ``near_q``; best effort for an unreachable ``p``.
        Must be deterministic: the same (p, near_q) gives the same answer."""
        ...

    def fk(self, q: Sequence[float]) -> Vec3:
        """Tool point (m, table frame) at joint positions ``q`` (rad)."""
        ...

    def command_joints(self, q: Sequence[float], qd: Sequence[float], qdd: Sequence[float]) -> None:
        """One period's joint setpoint: position (rad), velocity (rad/s), acceleration
        (rad/s^2) at the end of this period, from one ruckig trajectory within
        ``joint_limits``.  Same contract as ``command`` (ValueError for a malformed
        setpoint, DriverError when the arm cannot take commands)."""
        ...
