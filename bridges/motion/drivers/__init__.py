"""Arm drivers for the motion bridge: the interface (``base``) and a simulated arm (``sim_arm``)."""

from bridges.motion.drivers.base import Driver, DriverError, Vec3, check_vec3

__all__ = ["Driver", "DriverError", "Vec3", "check_vec3"]
