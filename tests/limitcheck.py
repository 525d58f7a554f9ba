"""An independent check of a command stream (p, v, a per period) against the motion limits.

Shared by the smoother's and the bridge core's tests.  Per interval k (between samples
k-1 and k) the caller says whether the braking limits may apply.  Position-only bounds
are exact for any C^2 piecewise-cubic motion with |jerk| <= J: a first difference / dt
is a mean velocity, a second difference / dt^2 a weighted mean of the acceleration over
two intervals, a third difference / dt^3 a weighted mean of the jerk over three
intervals.  The reported v must agree with the positions within the trapezoid error
J dt^2/12, the reported a with the velocities within J dt (at most two jerk switches per
period).

Tolerance: 1e-6 relative on every limit (ruckig's profiles sit exactly on their limits,
rounding lands either side), plus the rounding of the differences themselves,
16 eps |p|max / dt^n (8 ulps per n-th difference, doubled).  At |p| <= 3 m and dt = 1 ms
that is 1e-11 m/s, 1e-8 m/s^2 and 1e-5 m/s^3: far below anything a real violation would
produce (a 1 mm jump is a 1e6 m/s^3 third difference).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from bridges.motion.limits import MotionLimits


def check_stream(
    p: Sequence,
    v: Sequence,
    a: Sequence,
    braking: Sequence[bool],
    dt: float,
    limits: MotionLimits | None = None,
    vcap: Sequence[float | None] | None = None,
) -> None:
    """Assert the stream stays within ``limits``; ``braking[k]``: interval (k-1, k) may use the
    braking limits; ``vcap[k]``: a velocity scale that must hold at sample k, or None."""
    lim = limits if limits is not None else MotionLimits()
    vmax, amax, jmax = np.array(lim.max_velocity), np.array(lim.max_acceleration), np.array(lim.max_jerk)
    ab, jb = np.array(lim.brake_acceleration), np.array(lim.brake_jerk)
    p, v, a = np.array(p, float), np.array(v, float), np.array(a, float)
    brk = np.array(braking, bool)
    n = len(p)
    assert np.all(np.isfinite(p) & np.isfinite(v) & np.isfinite(a)), "non-finite command"
    eps = np.finfo(float).eps * max(1.0, float(np.abs(p).max()))
    a_env = np.where(brk[:, None], ab, amax)  # per interval ending at k
    j_env = np.where(brk[:, None], jb, jmax)
    rel = 1.0 + 1e-6

    # Reported values.
    assert np.all(np.abs(v) <= vmax * rel + 1e-12), f"velocity above max_velocity: {np.abs(v).max(axis=0)}"
    bad = np.abs(a[1:]) > a_env[1:] * rel + 1e-9
    assert not bad.any(), f"acceleration above limit at sample {np.argwhere(bad)[0]}"
    jerk = np.diff(a, axis=0) / dt
    bad = np.abs(jerk) > j_env[1:] * rel + 1e-6
    assert not bad.any(), f"jerk (from reported a) above limit at {np.argwhere(bad)[0]}: {jerk[bad][:3]}"
    for k, cap in enumerate(vcap or ()):
        if cap is not None:
            assert np.all(np.abs(v[k]) <= vmax * cap * rel + 1e-9), f"speed {v[k]} above the scaled cap {cap} at {k}"

    # Positions alone.
    d1 = np.diff(p, axis=0) / dt
    assert np.all(np.abs(d1) <= vmax * rel + 16 * eps / dt), "mean velocity from positions above max_velocity"
    if n >= 3:
        d2 = np.diff(p, 2, axis=0) / dt**2
        bad = np.abs(d2) > np.maximum(a_env[1:-1], a_env[2:]) * rel + 16 * eps / dt**2
        assert not bad.any(), f"acceleration from positions above limit at {np.argwhere(bad)[0]}"
    if n >= 4:
        d3 = np.diff(p, 3, axis=0) / dt**3
        env3 = np.maximum(np.maximum(j_env[1:-2], j_env[2:-1]), j_env[3:])
        bad = np.abs(d3) > env3 * rel + 16 * eps / dt**3
        assert not bad.any(), f"jerk from positions above limit at {np.argwhere(bad)[0]}: {d3[bad][:3]}"

    # Reported v and a against the positions.
    bad = np.abs(d1 - (v[1:] + v[:-1]) / 2.0) > j_env[1:] * dt**2 / 12.0 * rel + 16 * eps / dt + 1e-12
    assert not bad.any(), f"reported velocity inconsistent with positions at {np.argwhere(bad)[0]}"
    bad = np.abs(np.diff(v, axis=0) / dt - (a[1:] + a[:-1]) / 2.0) > j_env[1:] * dt * rel + 1e-9
    assert not bad.any(), f"reported acceleration inconsistent with velocities at {np.argwhere(bad)[0]}"
