"""The avatar driver: a VR avatar's hand, or a viewer's, is where the command puts it.

An ideal follower with nothing to simulate: ``actual()`` is the last command.  What an
avatar or a viewer renders is the bridge's ``bridge/<id>/command`` stream (the smoothed,
jerk-limited hand pose at the control rate) and ``hand/<id>/actual``; this driver is
what lets the bridge run its guards, watchdog and separation monitoring for an avatar
exactly as for an arm.
"""

from __future__ import annotations

from collections.abc import Sequence

from bridges.motion.drivers.base import DriverError, Vec3, check_vec3


class AvatarDriver:
    """A hand that follows its command exactly."""

    def __init__(self, start: Vec3, period_s: float = 0.001) -> None:
        self.name = "avatar"
        self.period_s = period_s
        self.keep_out = None  # a rendered hand has no body to go round
        self._p: Vec3 = check_vec3("start", start)
        self._running = False

    def start(self) -> None:
        self._running = True

    def command(self, p: Sequence[float], v: Sequence[float], a: Sequence[float]) -> None:
        if not self._running:
            raise DriverError("avatar driver not started")
        p3 = check_vec3("p", p)
        check_vec3("v", v)
        check_vec3("a", a)
        self._p = p3

    def actual(self) -> Vec3:
        return self._p

    def stop(self) -> None:
        self._running = False


def make(side: str, start: Vec3, period_s: float, options: dict[str, str]) -> AvatarDriver:
    """The ``papac.drivers`` plug-in ``avatar`` (no options)."""
    if options:
        raise ValueError(f"the avatar driver takes no options, got {sorted(options)}")
    return AvatarDriver(start, period_s)
