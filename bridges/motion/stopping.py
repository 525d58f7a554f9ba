"""Stop kinematics of one axis under a deceleration limit ``a`` (m/s^2) and a jerk limit ``j`` (m/s^3).

A stop from speed u at zero acceleration ramps the deceleration up at -j, holds it at a
if it gets there, and ramps it back at +j.  Below the knee u = a^2/j the deceleration
never reaches a (a triangular profile); above it, it does (trapezoidal).  The velocity
curve is point-symmetric about its midpoint, so the distance is B = u T / 2:

    T = 2 sqrt(u / j),  B = u^(3/2) / sqrt(j)           below the knee
    T = u / a + a / j,  B = u^2 / (2a) + u a / (2j)       above it

This is exactly what ruckig computes for one axis under the same limits.  Everything
here is pure: speeds m/s, distances m, times s.
"""

from __future__ import annotations

import math

from bridges.motion.vec import Vec3


def stop_from_speed(u: float, a: float, j: float) -> tuple[float, float]:
    """(T, B): time (s) and distance (m) of a jerk-limited stop from speed u (m/s) at zero acceleration."""
    if u <= 0.0:
        return 0.0, 0.0
    t = u / a + a / j if u * j >= a * a else 2.0 * math.sqrt(u / j)
    return t, 0.5 * u * t


def stoppable_speed(d: float, a: float, j: float) -> float:
    """Largest speed (m/s) from which a stop at zero initial acceleration covers at most ``d`` (m).

    The inverse of :func:`stop_from_speed` in its distance, in closed form on both branches.
    """
    if not d > 0.0:
        return 0.0
    u_knee = a * a / j
    if d <= u_knee * math.sqrt(u_knee / j):
        return (d * math.sqrt(j)) ** (2.0 / 3.0)
    return 0.5 * (-u_knee + math.sqrt(u_knee * u_knee + 8.0 * a * d))


def speed_for_budget(budget: float, v_h: float, t_r: float, a: float, j: float) -> float:
    """Largest u >= 0 (m/s) with R(u) = u T_r + v_h T(u) + B(u) <= ``budget`` (m).

    The room a robot moving at u towards a human approaching at ``v_h`` (m/s) uses up:
    its travel during the reaction time ``t_r`` (s), the human's travel during the stop
    and the stop itself.  R is increasing in u.  With v_h = t_r = 0 it is
    :func:`stoppable_speed` (the triangular branch is then solved iteratively).
    """
    u_knee = a * a / j  # above: trapezoidal deceleration; below: triangular
    t_knee, b_knee = stop_from_speed(u_knee, a, j)
    if u_knee * t_r + v_h * t_knee + b_knee <= budget:
        # R(u) = u^2/(2a) + u (T_r + v_h/a + a/(2j)) + v_h a/j: the positive root.
        b = t_r + v_h / a + a / (2.0 * j)
        return a * (-b + math.sqrt(b * b + 2.0 * (budget - v_h * a / j) / a))
    # Triangular branch, w = sqrt(u): f(w) = w^3/sqrt(j) + T_r w^2 + 2 v_h w/sqrt(j) - budget,
    # increasing and convex for w >= 0, so Newton from the knee (f >= 0) descends monotonically.
    sj = math.sqrt(j)
    w = math.sqrt(u_knee)
    for _ in range(30):
        f = w**3 / sj + t_r * w * w + 2.0 * v_h * w / sj - budget
        if f <= 1e-12:
            break
        w -= f / (3.0 * w * w / sj + 2.0 * t_r * w + 2.0 * v_h / sj)
    return max(w, 0.0) ** 2


def stopping_bound(v: Vec3, a: Vec3, a_max: Vec3, j_max: Vec3) -> tuple[float, float]:
    """Closed-form upper bounds (T_s s, B_s m) on a stop from velocity ``v`` and acceleration ``a``.

    Per axis, under the braking limits ``a_max`` (m/s^2) and ``j_max`` (m/s^3): the speed
    can still grow to v_pk = |v| + a^2/(2 J) while the acceleration is ramped towards
    braking; zeroing |a| takes |a|/J, braking from v_pk at most v_pk/A + A/J, and nothing
    moves faster than v_pk meanwhile.  T_s is the longest axis' time, B_s the Euclidean
    norm of the per-axis distance bounds.  For when no exact stop can be computed.
    """
    t_max, d2 = 0.0, 0.0
    for i in range(3):
        amax, jmax = a_max[i], j_max[i]
        v_pk = abs(v[i]) + a[i] * a[i] / (2.0 * jmax)
        t_i = abs(a[i]) / jmax + v_pk / amax + amax / jmax
        t_max = max(t_max, t_i)
        d2 += (v_pk * t_i) ** 2
    return t_max, math.sqrt(d2)
