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

from collections.abc import Sequence
from typing import Protocol, runtime_checkable

from bridges.motion.vec import Vec3, check_vec3
from papac_net.model.keepout import KeepOut

__all__ = ["Driver", "DriverError", "Vec3", "check_vec3"]  # check_vec3: for drivers to validate a setpoint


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
