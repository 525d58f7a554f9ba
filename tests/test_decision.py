"""Eq 8-10: fixed points, bifurcation at +-alpha_c, hysteresis, and the sign convention."""

import math

import pytest

from papac_net.model import decision
from papac_net.model.decision import ALPHA_C, alpha_pass, alpha_pick, fixed_points, stable_points
from papac_net.model.params import DecisionParams


def test_alpha_c_is_the_saddle_node_value():
    assert ALPHA_C == pytest.approx(2 / (3 * math.sqrt(3)))
    assert len(fixed_points(ALPHA_C * 0.99)) == 3
    assert len(fixed_points(ALPHA_C * 1.01)) == 1
    assert len(fixed_points(-ALPHA_C * 1.01)) == 1


@pytest.mark.parametrize("alpha", [-0.6, -0.3, 0.0, 0.2, 0.38, 0.5])
def test_fixed_points_solve_eq8(alpha):
    for x in fixed_points(alpha):
        assert decision.x_dot(x, alpha, 1.0) == pytest.approx(0.0, abs=1e-9)
    stable = stable_points(alpha)
    assert len(stable) == (2 if abs(alpha) < ALPHA_C else 1)


def _settle(x, alpha, p, t=2.0, dt=0.001):
    for _ in range(int(t / dt)):
        x = decision.integrate(x, alpha, dt, p)
    return x


def _sweep(alphas, x0, p):
    """Quasi-static sweep; returns the alpha at which x changed sign."""
    x = x0
    for a in alphas:
        x_new = _settle(x, a, p, t=0.5)
        if (x_new > 0) != (x > 0):
            return a
        x = x_new
    return None


def test_hysteresis_switch_points_near_alpha_c():
    p = DecisionParams(tau_x=0.05)
    up = [i * 0.005 for i in range(-120, 121)]
    # Start on the positive branch (alpha < -alpha_c side), sweep alpha up: stays until +alpha_c.
    a_up = _sweep(up, x0=+1.2, p=p)
    a_down = _sweep(list(reversed(up)), x0=-1.2, p=p)
    assert a_up is not None and a_down is not None
    assert a_up == pytest.approx(ALPHA_C, abs=0.02)
    assert a_down == pytest.approx(-ALPHA_C, abs=0.02)
    # Inside the bistable band the state depends on history.
    assert _settle(+1.0, 0.2, p) > 0 and _settle(-1.0, 0.2, p) < 0


def test_pick_sign_convention_nearer_hand_acts():
    p = DecisionParams()
    near, far = 0.2, 0.8
    assert alpha_pick(near, far, p) > ALPHA_C  # I am nearer: self mode (x < 0)
    assert alpha_pick(far, near, p) < -ALPHA_C
    assert _settle(+1.0, alpha_pick(near, far, p), p) < 0
    assert _settle(-1.0, alpha_pick(far, near, p), p) > 0


def test_alone_uses_max_reach_and_picks_any_reachable_disc():
    p = DecisionParams()
    for d in (0.1, 0.5, 1.0, p.R_max * 0.9):
        assert alpha_pick(d, None, p, alone=True) > ALPHA_C


def test_pass_far_targets_push_toward_passing():
    p = DecisionParams()
    assert alpha_pass(0.3, p) > ALPHA_C  # near target: carry alone
    assert alpha_pass(0.8, p) < -ALPHA_C  # far target: pass
    assert alpha_pass(0.8, p) < alpha_pass(0.5, p) < alpha_pass(0.3, p)


def test_noise_is_scaled_and_optional():
    p0, p1 = DecisionParams(noise=0.0), DecisionParams(noise=1.0)
    assert decision.integrate(0.5, 0.0, 0.001, p0, gauss=3.0) == decision.integrate(0.5, 0.0, 0.001, p0)
    assert decision.integrate(0.5, 0.0, 0.001, p1, gauss=3.0) != decision.integrate(0.5, 0.0, 0.001, p1)
