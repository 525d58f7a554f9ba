"""Eq 6 and eq 7: steering, obstacle repulsion, wrapping and the speed profile."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from papac_net.model import heading, speed
from papac_net.model.angles import wrap
from papac_net.model.params import HeadingParams, SpeedParams


@given(st.floats(-50, 50))
def test_wrap_range(a):
    w = wrap(a)
    assert -math.pi < w <= math.pi
    assert math.isclose(math.cos(w), math.cos(a), abs_tol=1e-9)
    assert math.isclose(math.sin(w), math.sin(a), abs_tol=1e-9)


def test_goal_across_the_seam_attracts_the_short_way():
    p = HeadingParams()
    # Heading just below +pi, goal just above -pi: the short way round is to turn left (+).
    acc = heading.phi_ddot(math.pi - 0.1, 0.0, -math.pi + 0.1, 0.5, (), p)
    assert acc > 0


@settings(max_examples=40, deadline=None)
@given(st.floats(-math.pi, math.pi), st.floats(-math.pi, math.pi))
def test_heading_settles_on_a_static_goal_from_any_initial_heading(phi0, theta_g):
    p = HeadingParams()
    phi, phi_dot, dt = phi0, 0.0, 0.001
    for _ in range(3000):
        phi_dot += heading.phi_ddot(phi, phi_dot, theta_g, 0.5, (), p) * dt
        phi += phi_dot * dt
    assert abs(wrap(phi - theta_g)) < math.radians(1.0)
    assert abs(phi_dot) < 0.05


def _turn_with_obstacle(side: float) -> float:
    """Heading +x toward a goal straight ahead, obstacle 10 cm ahead and to one side."""
    p = HeadingParams()
    theta_o = side * math.radians(20)
    return heading.phi_ddot(0.0, 0.0, 0.0, 0.6, [(theta_o, 0.1)], p)


def test_obstacle_to_the_left_turns_right_and_vice_versa():
    assert _turn_with_obstacle(+1) < 0  # obstacle left (ccw) -> turn right (cw)
    assert _turn_with_obstacle(-1) > 0


def test_obstacle_repulsion_decays_with_distance_exp_minus_c4_d():
    p = HeadingParams()
    near = heading.obstacle_term(0.0, math.radians(20), 0.05, p)
    far = heading.obstacle_term(0.0, math.radians(20), 0.5, p)
    assert abs(near) > abs(far) > 0
    assert far / near == __import__("pytest").approx(math.exp(-p.c4 * 0.45))


def test_speed_peaks_early_and_decays_toward_the_goal():
    p = SpeedParams()
    d, v, v_dot, dt = 0.9, 0.0, 0.0, 0.001
    speeds = []
    t = 0.0
    while d > 0.005 and t < 5.0:
        v_dot += speed.v_ddot(v, v_dot, speed.target_speed(d, p), p) * dt
        v += v_dot * dt
        d -= v * dt
        speeds.append(v)
        t += dt
    assert d <= 0.005, "the hand reaches the goal"
    i_peak = max(range(len(speeds)), key=speeds.__getitem__)
    assert i_peak < len(speeds) / 2
    assert speeds[-1] < 0.05 * speeds[i_peak]
    # After the peak, speed only falls (no overshoot-driven second peak).
    tail = speeds[i_peak:]
    assert all(b <= a + 1e-9 for a, b in zip(tail, tail[1:]))


def test_obstacle_slowing_only_for_an_approaching_obstacle_and_switchable():
    on, off = SpeedParams(obstacle_slowing=True), SpeedParams(obstacle_slowing=False)
    free = speed.target_speed(0.5, on)
    assert speed.target_speed(0.5, on, closing=1.0, d_o=0.1) < 0.7 * free
    assert speed.target_speed(0.5, on, closing=-1.0, d_o=0.1) == free  # receding
    assert speed.target_speed(0.5, on, closing=1.0, d_o=1.0) > 0.99 * free  # far away
    assert speed.target_speed(0.5, off, closing=1.0, d_o=0.1) == free
    assert speed.target_speed(0.5, on, closing=5.0, d_o=0.0) == 0.0  # never negative


def test_the_agents_inlined_step_matches_the_reference_equations():
    """HandAgent.step inlines eq 6 and eq 7 for speed; it must compute what heading.py and
    speed.py compute, obstacle term and slowing included."""
    from papac_net.model import Disc, HandAgent, ModelParams, Perception, Seat

    prm = ModelParams().agent
    a = HandAgent(prm, dt=0.001)
    a.seat(Seat("A", (0.3, 0.15), (0.0, 0.0)), place_at_rest=True)
    a.phi, a.phi_dot, a.v, a.v_dot, a.x_s = 2.5, 0.7, 0.8, -1.5, -1.0  # mid-movement, picking
    per = Perception(
        disc=Disc.FREE,
        disc_x=-0.6,
        disc_y=0.42,
        coactor_present=True,
        coactor_known=True,
        co_x=0.1,
        co_y=0.3,
        co_vx=0.5,
        co_vy=-0.6,
    )
    x, y, phi, phi_dot, v, v_dot = a.x, a.y, a.phi, a.phi_dot, a.v, a.v_dot
    d_g = math.hypot(per.disc_x - x, per.disc_y - y)
    theta_g = math.atan2(per.disc_y - y, per.disc_x - x)
    ox, oy = per.co_x - x, per.co_y - y
    d_o = math.hypot(ox, oy)
    acc = heading.phi_ddot(phi, phi_dot, theta_g, d_g, [(math.atan2(oy, ox), d_o)], prm.heading)
    closing = -(ox * per.co_vx + oy * per.co_vy) / d_o
    assert closing > 0  # the slowing term is exercised
    vdd = speed.v_ddot(v, v_dot, speed.target_speed(d_g, prm.speed, closing, d_o), prm.speed)
    a.step(per)
    assert a.phi_dot == __import__("pytest").approx(phi_dot + acc * 0.001, rel=1e-12, abs=1e-12)
    assert a.v_dot == __import__("pytest").approx(v_dot + vdd * 0.001, rel=1e-12, abs=1e-12)
