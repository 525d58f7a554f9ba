"""Speed dynamics, eq 7, with the obstacle-dependent slowing the paper's Discussion asks for.

    v'' = -b_v v' - k_v (v - v*),   v* = C_v (1 - exp(-d_g)) * s

The paper has s = 1.  Its Discussion notes that PAPAc's speed ignores obstacles, so a
moving obstacle can run into it, and proposes an obstacle term on the speed.  We add one,
switchable (``SpeedParams.obstacle_slowing``):

    s = max(0, 1 - k_vo * closing * exp(-c_vo d_o))

where ``closing`` (m/s, >= 0) is the rate at which the distance to the obstacle shrinks.
A still or receding obstacle leaves the speed alone; a fast approach close by stops it.
"""

from __future__ import annotations

import math

from papac_net.model.params import SpeedParams

_exp = math.exp


def target_speed(d_g: float, p: SpeedParams, closing: float = 0.0, d_o: float = math.inf) -> float:
    """The speed eq 7 relaxes toward (m/s), given goal distance d_g (m).

    ``closing`` (m/s) and ``d_o`` (m) describe the nearest obstacle; ignored unless
    ``p.obstacle_slowing``.
    """
    v_star = p.C_v * (1.0 - _exp(-d_g))
    if p.obstacle_slowing and closing > 0.0:
        s = 1.0 - p.k_vo * closing * _exp(-p.c_vo * d_o)
        v_star *= s if s > 0.0 else 0.0
    return v_star


def v_ddot(v: float, v_dot: float, v_star: float, p: SpeedParams) -> float:
    """Eq 7: acceleration of the speed (m/s^3) toward ``v_star`` (m/s)."""
    return -p.b_v * v_dot - p.k_v * (v - v_star)
