"""Heading dynamics, eq 6 of Lamb et al. (Fajen & Warren's steering model at hand scale).

    phi'' = -b_g phi' - k_g (phi - theta_g) (exp(-c1 d_g) + c2)
            + sum_j k_o (phi - theta_oj) exp(-c3 |phi - theta_oj|) exp(-c4 d_oj)

The paper prints the obstacle distance factor as exp(+c4 d_oj).  That is a typo: its own
text says the repulsion "decays exponentially as PAPAc moves away from any obstacles", and
Fajen & Warren (2003) use exp(-c4 d).  We implement exp(-c4 d).  Every angle difference is
wrapped to (-pi, pi] so a goal just across the +-pi seam attracts the short way round.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

from papac_net.model.angles import wrap
from papac_net.model.params import HeadingParams

_exp = math.exp


def goal_term(phi: float, theta_g: float, d_g: float, p: HeadingParams) -> float:
    """Goal attraction of eq 6 (rad/s^2); d_g in m."""
    return -p.k_g * wrap(phi - theta_g) * (_exp(-p.c1 * d_g) + p.c2)


def obstacle_term(phi: float, theta_o: float, d_o: float, p: HeadingParams) -> float:
    """Repulsion of one obstacle in eq 6 (rad/s^2); d_o in m.

    Positive (turn left) when heading to the left of the obstacle's direction, negative
    when to the right: the hand turns away from the side the obstacle is on.
    """
    e = wrap(phi - theta_o)
    return p.k_o * e * _exp(-p.c3 * abs(e)) * _exp(-p.c4 * d_o)


def phi_ddot(
    phi: float,
    phi_dot: float,
    theta_g: float,
    d_g: float,
    obstacles: Iterable[tuple[float, float]],
    p: HeadingParams,
) -> float:
    """Eq 6: angular acceleration of the heading (rad/s^2).

    ``obstacles`` yields ``(theta_o, d_o)``: direction (rad) and distance (m) of each.
    """
    acc = -p.b_g * phi_dot + goal_term(phi, theta_g, d_g, p)
    for theta_o, d_o in obstacles:
        acc += obstacle_term(phi, theta_o, d_o, p)
    return acc
