"""Affordance dynamics: eq 8 with the pick (eq 9) and pass (eq 10) control parameters.

    x' = (-alpha + x - x^3) / tau_x                        (eq 8, with a time scale)

Fixed points solve x - x^3 = alpha.  The system is bistable for |alpha| < alpha_c =
2 / (3 sqrt 3) ~ 0.385 (the paper says "approximately 0.35") and monostable outside, so
the mode a hand is in depends on where alpha came from: hysteresis.  The state x is kept
from one decision to the next.

Sign convention (ours): x < 0 is the *self* mode (pick the disc up; carry it alone),
x > 0 the *co-actor* mode (leave it to the co-actor; pass it).  With eq 9 and eq 10 as
printed, alpha > 0 (the disc nearer to me than to the co-actor; the target within my
reach) drives x to the negative branch, so this is the convention the equations imply.
"""

from __future__ import annotations

import math

import numpy as np

from papac_net.model.params import DecisionParams

ALPHA_C: float = 2.0 / (3.0 * math.sqrt(3.0))
"""Critical |alpha| of eq 8's saddle-node bifurcations (dimensionless)."""


def x_dot(x: float, alpha: float, tau_x: float) -> float:
    """Eq 8: rate of change of the mode variable (1/s)."""
    return (-alpha + x - x * x * x) / tau_x


def fixed_points(alpha: float) -> list[float]:
    """Real fixed points of eq 8 (solutions of x - x^3 = alpha), ascending."""
    roots = np.roots([1.0, 0.0, -1.0, alpha])
    return sorted(float(r.real) for r in roots if abs(r.imag) < 1e-9)


def stable_points(alpha: float) -> list[float]:
    """The stable fixed points of eq 8 (where d(x - x^3)/dx = 1 - 3x^2 < 0)."""
    return [x for x in fixed_points(alpha) if 1.0 - 3.0 * x * x < 0.0]


def alpha_pick(d_s: float, d_sc: float | None, p: DecisionParams, alone: bool = False) -> float:
    """Eq 9: control parameter of the pick decision (dimensionless).

    ``d_s`` (m): my hand to the disc; ``d_sc`` (m): the co-actor's hand to the disc.
    Alone (no co-actor present; the paper's dynamic reach) only my own term counts, scaled
    by the maximum reach, so a reachable disc is always picked.
    """
    if alone or d_sc is None:
        return (p.sigma_s - d_s / p.R_max) * p.delta_s
    return (p.sigma_s - d_s / p.R_s) * p.delta_s - (p.sigma_sc - d_sc / p.R_sc) * p.delta_sc


def alpha_pass(d_p: float, p: DecisionParams) -> float:
    """Eq 10: control parameter of the pass decision (dimensionless).

    ``d_p`` (m): my resting location to the target.  Far targets make alpha negative,
    toward the pass mode.
    """
    return (p.sigma_p - d_p / p.R_p) * p.delta_p


def integrate(x: float, alpha: float, dt: float, p: DecisionParams, gauss: float = 0.0) -> float:
    """One Euler(-Maruyama) step of eq 8 over ``dt`` (s).

    ``gauss`` is a standard normal draw, scaled here by ``p.noise * sqrt(dt)``.
    """
    x = x + dt * x_dot(x, alpha, p.tau_x)
    if gauss and p.noise:
        x += p.noise * math.sqrt(dt) * gauss
    return x
