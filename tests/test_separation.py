"""Speed and separation monitoring: the S_p formula, the state machine, the velocity filter,
and a closed-loop adversarial scenario with the real smoother (ruckig) in the loop.

Run as a script for the full sweep and the worst margin:
    .venv/bin/python tests/test_separation.py
"""

from __future__ import annotations

import dataclasses
import math
import random
import sys
from dataclasses import dataclass

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bridges.motion.limits import MotionLimits
from bridges.motion.separation import (
    HumanVelocityFilter,
    SeparationConfig,
    SeparationMonitor,
    SsmState,
    protective_separation,
)
from bridges.motion.smoother import Smoother
from bridges.motion.stopping import stop_from_speed

DT = 0.001
CFG = SeparationConfig()
LIM = MotionLimits()
CZ = CFG.intrusion_distance_m + CFG.human_uncertainty_m + CFG.robot_uncertainty_m


def _monitor(cfg: SeparationConfig = CFG, stopped: bool = False) -> SeparationMonitor:
    m = SeparationMonitor(cfg, LIM)
    m.reset(start_stopped=stopped)
    return m


# --------------------------------------------------------------------- config


@pytest.mark.parametrize(
    "field, value, needle",
    [
        ("loop_period_s", 0.0, "loop_period_s: must be > 0"),
        ("system_reaction_time_s", -0.01, "system_reaction_time_s: must be >= 0"),
        ("intrusion_distance_m", math.nan, "intrusion_distance_m"),
        ("human_uncertainty_m", math.inf, "human_uncertainty_m"),
        ("slow_band_m", 0.0, "slow_band_m"),
        ("assumed_human_speed_mps", 1.0, "assumed_human_speed_mps: must be >= 1.6"),
        ("stale_after_s", 1.0, "stale_after_s: must be <= max_tracker_age_s"),
        ("resume_hold_s", "0.5", "resume_hold_s: expected a number"),
    ],
)
def test_config_refuses_bad_values_naming_the_field(field, value, needle):
    with pytest.raises(ValueError, match=needle):
        SeparationConfig(**{field: value})


# --------------------------------------------------------------------- formula


def test_protective_separation_formula_term_by_term():
    base = dict(v_h=1.5, v_r=0.8, t_r=0.1, t_s=0.12, b_s=0.09, c=0.1, z_d=0.05, z_r=0.04)
    s = protective_separation(**base)
    assert s == pytest.approx(1.5 * (0.1 + 0.12) + 0.8 * 0.1 + 0.09 + 0.1 + 0.05 + 0.04)
    # Each partial derivative is what the formula says.
    d = 1e-3
    partials = {
        "v_h": 0.1 + 0.12,
        "v_r": 0.1,
        "t_r": 1.5 + 0.8,
        "t_s": 1.5,
        "b_s": 1.0,
        "c": 1.0,
        "z_d": 1.0,
        "z_r": 1.0,
    }
    for name, slope in partials.items():
        bumped = dict(base, **{name: base[name] + d})
        assert (protective_separation(**bumped) - s) / d == pytest.approx(slope, rel=1e-9), name


def test_monitor_assembles_the_terms_from_its_inputs():
    """Robot at the origin moving +x at 1 m/s; human 1.5 m along the line from the robot
    at 45 deg, moving towards the robot's position; check every term the monitor used."""
    cfg = dataclasses.replace(CFG, slow_band_m=0.01)
    m = _monitor(cfg)
    r_p, r_v = (0.0, 0.0, 0.0), (1.0, 0.0, 0.0)
    n = (math.sqrt(0.5), math.sqrt(0.5), 0.0)
    h_p = (1.5 * n[0], 1.5 * n[1], 0.0)
    h_v = (-1.2 * n[0] + 0.3 * n[1], -1.2 * n[1] - 0.3 * n[0], 0.0)  # 1.2 m/s approach + 0.3 lateral
    age, t_s, b_s = 0.03, 0.07, 0.04
    d = m.step(r_p, r_v, h_p, h_v, age, t_s, b_s)
    t_r = cfg.system_reaction_time_s + age + cfg.loop_period_s
    assert d.reaction_time_s == pytest.approx(t_r)
    assert d.human_speed_mps == pytest.approx(1.2)  # lateral part ignored
    assert d.robot_speed_mps == pytest.approx(math.sqrt(0.5))  # component towards the human
    assert not d.human_speed_assumed
    assert d.separation_m == pytest.approx(1.5)
    assert d.protective_distance_m == pytest.approx(1.2 * (t_r + t_s) + math.sqrt(0.5) * t_r + b_s + CZ)


def test_receding_parties_count_zero_speed():
    m = _monitor()
    d = m.step((0, 0, 0), (-1.0, 0, 0), (1.0, 0, 0), (2.0, 0.0, 0.0), 0.02, 0.0, 0.0)
    assert d.human_speed_mps == 0.0 and d.robot_speed_mps == 0.0
    assert d.protective_distance_m == pytest.approx(CZ)


def test_stale_or_unknown_velocity_uses_the_conservative_speed():
    m = _monitor()
    slow = (-0.2, 0.0, 0.0)  # approaching at only 0.2 m/s, per the (stale) tracker
    fresh = m.step((0, 0, 0), (0, 0, 0), (1.0, 0, 0), slow, CFG.stale_after_s, 0.0, 0.0)
    assert fresh.human_speed_mps == pytest.approx(0.2) and not fresh.human_speed_assumed
    stale = m.step((0, 0, 0), (0, 0, 0), (1.0, 0, 0), slow, CFG.stale_after_s + 0.001, 0.0, 0.0)
    assert stale.human_speed_assumed and stale.human_speed_mps == CFG.assumed_human_speed_mps
    unknown = m.step((0, 0, 0), (0, 0, 0), (1.0, 0, 0), None, 0.01, 0.0, 0.0)
    assert unknown.human_speed_assumed and unknown.human_speed_mps == 2.0
    # A measured speed above the assumed one is used as measured, not clipped.
    fast = m.step((0, 0, 0), (0, 0, 0), (3.0, 0, 0), (-2.6, 0, 0), 0.01, 0.0, 0.0)
    assert fast.human_speed_mps == pytest.approx(2.6)
    assert SeparationConfig(assumed_human_speed_mps=1.6).assumed_human_speed_mps == 1.6


@pytest.mark.parametrize(
    "human_p, age, robot_p, reason",
    [
        (None, 0.01, (0, 0, 0), "no human"),
        ((1.0, 0, 0), CFG.max_tracker_age_s + 0.01, (0, 0, 0), "tracker age"),
        ((1.0, 0, 0), math.nan, (0, 0, 0), "tracker age"),
        ((math.nan, 0, 0), 0.01, (0, 0, 0), "no human"),
        ((1.0, 0, 0), 0.01, (0, math.inf, 0), "invalid robot"),
    ],
)
def test_missing_or_invalid_input_stops(human_p, age, robot_p, reason):
    m = _monitor()
    d = m.step(robot_p, (0, 0, 0), human_p, (0, 0, 0), age, 0.0, 0.0)
    assert d.state is SsmState.PROTECTIVE_STOP and d.v_scale == 0.0 and reason in d.reason


# --------------------------------------------------------------------- state machine


def _at(m: SeparationMonitor, sep: float, r_v=(0.0, 0.0, 0.0), h_v=(0.0, 0.0, 0.0), t_s=0.0, b_s=0.0):
    """One step with the human at ``sep`` along +x from the robot at the origin."""
    return m.step((0, 0, 0), r_v, (sep, 0, 0), h_v, 0.02, t_s, b_s)


def test_states_follow_the_separation():
    m = _monitor()
    sp = _at(m, 5.0).protective_distance_m  # a static scene: S_p does not depend on sep
    assert _at(m, sp + CFG.slow_band_m + 0.01).state is SsmState.TRACKING
    d = _at(m, sp + 0.5 * CFG.slow_band_m)
    assert d.state is SsmState.SLOWED and 0.0 < d.v_scale < 1.0
    d = _at(m, sp - 0.001)
    assert d.state is SsmState.PROTECTIVE_STOP and d.v_scale == 0.0


def test_slowed_is_left_only_beyond_the_band_plus_hysteresis():
    m = _monitor()
    sp = _at(m, 5.0).protective_distance_m
    band, hyst = CFG.slow_band_m, CFG.slow_hysteresis_m
    assert _at(m, sp + band + 0.5 * hyst).state is SsmState.TRACKING  # entering: the band alone
    assert _at(m, sp + band - 0.01).state is SsmState.SLOWED
    d = _at(m, sp + band + 0.5 * hyst)  # leaving: band + hysteresis
    assert d.state is SsmState.SLOWED and d.v_scale > 0.0
    assert _at(m, sp + band + hyst + 0.001).state is SsmState.TRACKING


def test_stop_is_held_and_resumes_with_hysteresis():
    m = _monitor()
    sp = _at(m, 5.0).protective_distance_m
    hold = round(CFG.resume_hold_s / DT)
    assert _at(m, sp - 0.01).state is SsmState.PROTECTIVE_STOP
    # Back above S_p but not by the resume margin: stays stopped, however long.
    for _ in range(3 * hold):
        assert _at(m, sp + 0.5 * CFG.resume_margin_m).state is SsmState.PROTECTIVE_STOP
    # Clear by the margin, but interrupted just before the hold time: the timer restarts.
    clear = sp + CFG.resume_margin_m + 0.2
    for _ in range(hold - 2):
        assert _at(m, clear).state is SsmState.PROTECTIVE_STOP
    assert _at(m, sp + 0.5 * CFG.resume_margin_m).state is SsmState.PROTECTIVE_STOP
    for _ in range(hold - 1):
        assert _at(m, clear).state is SsmState.PROTECTIVE_STOP
    # Exactly at the hold time it resumes, into whichever state the separation calls for.
    assert _at(m, clear).state is SsmState.TRACKING
    assert _at(m, clear).state is SsmState.TRACKING


def test_monitor_starts_stopped_by_default():
    m = SeparationMonitor(CFG, LIM)
    assert _at(m, 5.0).state is SsmState.PROTECTIVE_STOP
    for _ in range(round(CFG.resume_hold_s / DT) - 2):
        _at(m, 5.0)
    assert _at(m, 5.0).state is SsmState.TRACKING


def test_slowed_scale_decreases_with_closeness_and_keeps_the_condition():
    """Robot at full x speed towards an approaching human; sweep the separation through the band.

    For each separation: v_scale in (0, 1), non-increasing as the human gets closer, and a
    robot moving at the allowed speed would still have separation >= S_p, using ruckig's
    own stopping time and distance for that speed (from the Smoother, not the closed form).
    """
    m = _monitor()
    sm = Smoother(LIM, DT)
    v_h, r_v = 1.5, (2.0, 0.0, 0.0)
    est = sm.stopping((0, 0, 0), r_v, (0, 0, 0))
    sp = _at(m, 5.0, r_v, (-v_h, 0, 0), est.time_s, est.distance_m).protective_distance_m
    scales = []
    for i in range(1, 60):
        sep = sp + CFG.slow_band_m * (1 - i / 60)
        d = _at(m, sep, r_v, (-v_h, 0, 0), est.time_s, est.distance_m)
        assert d.state is SsmState.SLOWED and 0.0 < d.v_scale < 1.0
        scales.append(d.v_scale)
        # The speed this scale allows in the worst direction, and ruckig's stop from it.
        u = d.v_scale * LIM.max_speed
        allowed = sm.stopping((0, 0, 0), (min(u, LIM.max_velocity[0]), 0, 0), (0, 0, 0))
        sp_allowed = protective_separation(
            v_h,
            u,
            d.reaction_time_s,
            allowed.time_s,
            allowed.distance_m,
            CFG.intrusion_distance_m,
            CFG.human_uncertainty_m,
            CFG.robot_uncertainty_m,
        )
        assert sp_allowed <= sep + 1e-9
    assert all(b <= a + 1e-12 for a, b in zip(scales, scales[1:]))
    assert scales[0] > 5 * scales[-1]


def test_passing_a_still_hand_close_by_settles_at_a_useful_speed_and_keeps_the_condition():
    """The robot passes a resting hand 0.18 m away (C + Z = 0.14 m), moving across the line
    of centres, so only its stop counts.  Iterate the bridge's loop on v_scale alone (the
    speed the scale allows is the speed of the next period) until it settles: it must
    settle above a crawl and, with ruckig's own stop from that speed, keep S_p below the
    separation.  With phi = margin / band alone it settled at 0.10 m/s."""
    m = _monitor()
    sm = Smoother(LIM, DT)
    sep, u = 0.18, 0.0  # from rest: the scale lets it speed up to where it settles
    for _ in range(200):
        est = sm.stopping((0, 0, 0), (0.0, u, 0.0), (0, 0, 0))  # along y: across the line to the human
        d = _at(m, sep, (0.0, u, 0.0), (0, 0, 0), est.time_s, est.distance_m)
        assert d.state is SsmState.SLOWED, d
        u = d.v_scale * LIM.max_speed
    assert 0.25 < u < 0.5, u
    est = sm.stopping((0, 0, 0), (0.0, u, 0.0), (0, 0, 0))
    assert _at(m, sep, (0.0, u, 0.0), (0, 0, 0), est.time_s, est.distance_m).protective_distance_m < sep


def test_the_band_counts_the_robots_own_travel_only_as_far_as_it_approaches():
    """A hand at rest next to a still human hand (room of 1 cm, the scene of a robot that
    has just passed the human a disc): steered away or across, its travel during T_r does
    not close the separation, so the band lets it go faster than toward the human, where
    it is the same as with no heading.  The condition holds at the speed allowed away:
    ruckig's stop from it, with v_r = 0, keeps S_p below the separation."""
    sm = Smoother(LIM, DT)
    sep = CZ + 0.01  # a still human hand: S_h = C + Z_d + Z_r

    def scale(heading):
        m = _monitor()
        d = m.step((0, 0, 0), (0, 0, 0), (sep, 0, 0), (0, 0, 0), 0.02, 0.0, 0.0, heading)
        assert d.state is SsmState.SLOWED, d
        return d.v_scale, d.reaction_time_s

    toward, _ = scale((1.0, 0.0, 0.0))
    unknown, _ = scale(None)
    oblique, _ = scale((1.0, 1.0, 0.0))
    across, _ = scale((0.0, -0.3, 0.0))
    away, t_r = scale((-0.5, 0.0, 0.0))
    assert toward == unknown == scale((0.0, 0.0, 0.0))[0]
    assert toward < oblique < across == away
    assert away > 2.0 * toward, (away, toward)
    u = away * LIM.max_speed
    est = sm.stopping((0, 0, 0), (-min(u, LIM.max_velocity[0]), 0, 0), (0, 0, 0))
    s_p = protective_separation(
        0.0,
        0.0,
        t_r,
        est.time_s,
        est.distance_m,
        CFG.intrusion_distance_m,
        CFG.human_uncertainty_m,
        CFG.robot_uncertainty_m,
    )
    assert s_p <= sep


@settings(max_examples=200, deadline=None)
@given(st.floats(0.0, 2.5), st.floats(0.0, 0.6), st.floats(0.01, 3.0), st.floats(0.0, 1.0))
def test_slowed_scale_solves_the_budget(v_h, t_r, budget, phi):
    """The speed behind v_scale is the largest u with R(u) <= budget (bisection as the oracle)."""
    m = _monitor()
    a, j = min(LIM.brake_acceleration), min(LIM.brake_jerk)

    def r(u):
        t, b = stop_from_speed(u, a, j)
        return u * t_r + v_h * t + b

    u = m._speed_for_budget(budget, v_h, t_r)
    lo, hi = 0.0, 100.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if r(mid) <= budget else (lo, mid)
    assert u == pytest.approx(lo, rel=1e-7, abs=1e-9)


# --------------------------------------------------------------------- velocity filter


def test_filter_is_exact_for_constant_velocity_at_irregular_times_and_ignores_repeats():
    f = HumanVelocityFilter(cutoff_hz=8.0)
    v = (1.2, -0.7, 0.3)
    rng = random.Random(3)
    t = 0.0
    assert f.update(t, (0, 0, 0)) is None
    for _ in range(50):
        t += rng.uniform(0.004, 0.02)
        p = tuple(c * t for c in v)
        got = f.update(t, p)
        assert got == pytest.approx(v, abs=1e-9)
        assert f.update(t, p) == pytest.approx(v, abs=1e-9)  # repeated sample
        assert f.update(t - 0.005, (9, 9, 9)) == pytest.approx(v, abs=1e-9)  # out of order
        assert f.update(t + 0.0005, (9, 9, 9)) == pytest.approx(v, abs=1e-9)  # near-duplicate
    assert f.last_time == pytest.approx(t)


def test_filter_step_response_has_the_configured_time_constant():
    fc = 8.0
    f = HumanVelocityFilter(cutoff_hz=fc)
    f.update(0.0, (0, 0, 0))
    t0 = 1 / 120
    f.update(t0, (0, 0, 0))  # at rest: v = 0
    tau = 1 / (2 * math.pi * fc)
    # From t0 the hand moves at 1 m/s; samples at irregular 3/5/7 ms, the last one at t0 + tau.
    times, t, i = [], t0, 0
    while t + 0.007 < t0 + tau:
        t += (0.003, 0.005, 0.007)[i % 3]
        times.append(t)
        i += 1
    times.append(t0 + tau)
    for t in times:
        f.update(t, (t - t0, 0, 0))
    # Exact discretisation: after one time constant the step has reached 1 - 1/e,
    # whatever the sample times were.
    assert f.velocity[0] == pytest.approx(1 - math.exp(-1), abs=1e-12)


def test_filter_gap_restarts_and_garbage_is_rejected():
    f = HumanVelocityFilter(max_gap_s=0.25)
    f.update(0.0, (0, 0, 0))
    f.update(0.01, (0.01, 0, 0))
    assert f.velocity == pytest.approx((1.0, 0, 0))
    assert f.update(0.5, (0.5, 0, 0)) is None  # gap: unknown again
    assert f.update(0.51, (0.53, 0, 0)) == pytest.approx((3.0, 0, 0))  # restart, no lag from 0
    before = f.velocity
    for bad in ((math.nan, 0, 0), (0, math.inf, 0), (1, 2)):
        with pytest.raises(ValueError):
            f.update(0.52, bad)
    with pytest.raises(ValueError):
        f.update(math.nan, (0, 0, 0))
    assert f.velocity == before and f.last_time == 0.51


# --------------------------------------------------------------------- closed loop


@dataclass
class Outcome:
    min_moving_margin: float  # min over periods with |v| >= 1e-3 of separation - (C + Z_d + Z_r)
    rest_margin: float | None  # separation when the robot last came to rest before the
    # human reached C + Z_d + Z_r, minus C + Z_d + Z_r (None: never reached)
    reached_cz: bool
    stops: int
    slowed_periods: int
    spurious_stop: bool  # a stop began while the true separation was beyond S_p + band
    errors: int  # ruckig failures answered by braking (Smoother.fallback_count)
    ruckig_errors: int  # all ruckig failures, including recovered ones
    robot_at_closest: tuple | None  # where the robot was when the human came closest


def _norm(v) -> float:
    return math.sqrt(sum(x * x for x in v))


def simulate(
    theta: float,
    elev: float,
    speed: float,
    robot_dir,
    robot_speed: float,
    pursuit: bool = False,
    offset: float = 0.0,
    goal=None,
    onset_s: float | None = None,
    dropout_s: float | None = None,
    start_distance: float = 1.6,
    cfg: SeparationConfig = CFG,
    seed: int = 0,
    latency_s: float = 0.040,
    rate_hz: float = 120.0,
    t_end: float = 2.0,
) -> Outcome:
    """The motion bridge's loop at 1 kHz against a human hand moving at constant speed.

    Robot: starts at (0, 0, 0.3) at ``robot_speed`` along ``robot_dir``, following a
    setpoint that keeps moving that way at that speed (the agent does not wait), through
    the Smoother with the monitor's v_scale, braking when it says stop.  Human: at t = 0
    ``start_distance`` from the robot in direction (``theta``,
    ``elev``), moving at ``speed`` since forever (or standing still until ``onset_s``):

    * straight line (``pursuit`` False): constant velocity towards ``goal``, by default
      the first point on the robot's course it could reach, shifted sideways by
      ``offset``;
    * ``pursuit``: re-aimed every 10 ms at the robot's current position shifted sideways
      by ``offset`` (piecewise-constant velocity), so the charge arrives whatever the
      robot does, unless the robot outruns it.

    Tracker: has been sampling since t = -0.5 s at ``rate_hz`` with +-1 ms capture
    jitter, 5 % lost, delivered ``latency_s`` +-5 ms later, none captured after
    ``dropout_s``.
    """
    rng = random.Random(seed)
    sm = Smoother(LIM, DT)
    mon = SeparationMonitor(cfg, LIM)
    mon.reset(start_stopped=False)
    filt = HumanVelocityFilter()
    p0 = (0.0, 0.0, 0.3)
    dn = _norm(robot_dir)
    if dn > 0:
        d = tuple(x / dn for x in robot_dir)
        v0 = tuple(robot_speed * x for x in d)
    else:
        v0 = (0.0, 0.0, 0.0)
    sm.reset(p0, v0)
    u = (math.cos(elev) * math.cos(theta), math.cos(elev) * math.sin(theta), math.sin(elev))
    side = (-math.sin(theta), math.cos(theta), 0.0)
    h0 = tuple(p0[i] + start_distance * u[i] for i in range(3))
    if goal is None:
        if pursuit:
            t = 0.0
        else:
            # The first moment the human could meet the robot on its course (1 ms scan).
            t = 0.0
            while t < 10.0 and _norm([p0[i] + v0[i] * t - h0[i] for i in range(3)]) > abs(speed) * max(
                t - (onset_s or 0.0), 0.0
            ):
                t += 0.001
        goal = tuple(p0[i] + v0[i] * t + offset * side[i] for i in range(3))
    w = [goal[i] - h0[i] for i in range(3)]
    hv0 = tuple(speed * x / _norm(w) for x in w)

    hist = [h0]  # true human position at n * DT, n >= 0

    def human_at(tc: float):
        if tc < 0.0:
            return h0 if onset_s is not None else tuple(h0[i] + hv0[i] * tc for i in range(3))
        k = int(tc / DT)
        f = tc / DT - k
        a, b = hist[k], hist[min(k + 1, len(hist) - 1)]
        return tuple(a[i] + f * (b[i] - a[i]) for i in range(3))

    deliveries = []
    k = -int(0.5 * rate_hz)
    while k / rate_hz < t_end:
        tc = k / rate_hz + rng.uniform(-0.001, 0.001)
        if rng.random() > 0.05 and (dropout_s is None or tc < dropout_s):
            deliveries.append((tc + latency_s + rng.uniform(-0.005, 0.005), tc))
        k += 1
    deliveries.sort()

    out = Outcome(math.inf, None, False, 0, 0, False, 0, 0, None)
    di, latest = 0, None
    last_rest_margin = None
    was_moving, prev_state = True, None
    closest = math.inf
    h, hv = h0, hv0
    for n in range(int(t_end / DT)):
        t = n * DT
        while di < len(deliveries) and deliveries[di][0] <= t:
            tc = deliveries[di][1]
            hp = human_at(tc)
            filt.update(tc, hp)
            latest = (tc, hp)
            di += 1
        stop = sm.stopping()
        r_p, r_v, _ = sm.state
        if latest is None:
            dec = mon.step(r_p, r_v, None, None, 0.0, stop.time_s, stop.distance_m)
        else:
            dec = mon.step(r_p, r_v, latest[1], filt.velocity, t - latest[0], stop.time_s, stop.distance_m)
        if dec.state is SsmState.PROTECTIVE_STOP and prev_state is not SsmState.PROTECTIVE_STOP:
            out.stops += 1
            # A stop on a good measurement while the human is truly beyond S_p + band is
            # spurious (stops for a lost or stale tracker are not).
            if (
                not dec.human_speed_assumed
                and _norm([a - b for a, b in zip(h, r_p)]) > dec.protective_distance_m + cfg.slow_band_m
            ):
                out.spurious_stop = True
        out.slowed_periods += dec.state is SsmState.SLOWED
        prev_state = dec.state
        if dec.state is SsmState.PROTECTIVE_STOP:
            p, v, _ = sm.brake()
        else:
            setpoint = (p0[0] + v0[0] * t, p0[1] + v0[1] * t, p0[2] + v0[2] * t)
            p, v, _ = sm.step(setpoint, v0, dec.v_scale)
        # The human moves on to t + DT (the time the commanded state is for).
        if onset_s is None or t >= onset_s:
            if pursuit and n % 10 == 0:
                w = [r_p[i] + offset * side[i] - h[i] for i in range(3)]
                wn = _norm(w)
                if wn > 1e-9:
                    hv = tuple(speed * x / wn for x in w)
            h = (h[0] + hv[0] * DT, h[1] + hv[1] * DT, h[2] + hv[2] * DT)
        hist.append(h)
        sep = _norm([a - b for a, b in zip(h, p)])
        moving = _norm(v) >= 1e-3
        if moving:
            out.min_moving_margin = min(out.min_moving_margin, sep - CZ)
        elif was_moving:
            last_rest_margin = sep - CZ
        was_moving = moving
        if sep <= CZ:
            out.reached_cz = True
            out.rest_margin = None if moving else last_rest_margin
            break  # the rest (the hand passing through the robot's) proves nothing more
        if sep < closest:
            closest, out.robot_at_closest = sep, p
        if t > 0.3 and sep > closest + 0.5:
            break  # the human has gone past
    out.errors = sm.fallback_count
    out.ruckig_errors = sm.error_count
    return out


# name: (direction, speed m/s).  The diagonal robot is slower, so that charges from
# across and behind catch it too.
ROBOT_MOTIONS = {"x": ((1.0, 0.0, 0.0), 2.0), "diagonal": ((1.0, 1.0, 0.3), 1.0), "still": ((0.0, 0.0, 0.0), 0.0)}


def adversarial_cases(full: bool = False):
    """(label, kwargs for ``simulate``): 12 directions x speeds x robot motions x kinds.

    Directions are relative to a robot moving along +x (2 m/s) or along a diagonal with
    some z (1 m/s): 0 deg is head-on (the robot moves towards the human), 90/270 deg
    across, 180 deg from behind (the robot moves away); elevations alternate 0 and
    +-20 deg.  Kinds: straight constant-velocity charges at the robot's course, and
    pursuits offset sideways by 0.1 m (within C + Z_d + Z_r, so they arrive).  ``full``
    adds 1.6 m/s, a still robot, and offsets 0.1 / 0.3 m (a near miss) for both kinds.
    """
    speeds = (1.0, 1.6, 2.0) if full else (1.0, 2.0)
    motions = ("x", "diagonal", "still") if full else ("x", "diagonal")
    kinds = (
        [(False, 0.0), (False, 0.1), (False, 0.3), (True, 0.0), (True, 0.1), (True, 0.3)]
        if full
        else [(False, 0.0), (True, 0.1)]
    )
    for mname in motions:
        rd, rs = ROBOT_MOTIONS[mname]
        for i in range(12):
            theta = 2 * math.pi * i / 12
            elev = (0.0, 0.35, -0.35)[i % 3]
            for speed in speeds:
                for pursuit, offset in kinds:
                    yield (
                        f"{mname} th={30 * i} el={elev:+.2f} v={speed} off={offset} "
                        f"{'pursuit' if pursuit else 'straight'}",
                        dict(
                            theta=theta,
                            elev=elev,
                            offset=offset,
                            speed=speed,
                            robot_dir=rd,
                            robot_speed=rs,
                            pursuit=pursuit,
                            seed=i,
                        ),
                    )


def _check(label: str, o: Outcome) -> None:
    assert o.errors == 0, label
    assert o.min_moving_margin > 0.0, f"{label}: robot moving at separation {o.min_moving_margin + CZ:.3f} m"
    if o.reached_cz:
        assert o.rest_margin is not None and o.rest_margin > 0.0, f"{label}: not at rest at C + Z"
    assert not o.spurious_stop, f"{label}: stopped while the human was beyond S_p + band"


def sweep(cases):
    """Simulate and check every case.

    Returns (worst rest margin, label), (worst moving margin, label) and the outcomes.
    """
    worst_moving = (math.inf, "")
    worst_rest = (math.inf, "")
    outcomes = {}
    for label, kw in cases:
        o = simulate(**kw)
        _check(label, o)
        outcomes[label] = o
        worst_moving = min(worst_moving, (o.min_moving_margin, label))
        if o.rest_margin is not None:
            worst_rest = min(worst_rest, (o.rest_margin, label))
    return worst_rest, worst_moving, outcomes


def test_adversarial_charges_find_the_robot_at_rest(capsys):
    cases = list(adversarial_cases())
    # Variants: a human that stands still for 0.3 s and then charges (the velocity filter
    # must catch up), and a tracker that dies 0.15 s in while the human keeps coming.
    for label, kw in cases[::5]:
        cases.append((label + " onset", dict(kw, onset_s=0.3)))
        cases.append((label + " dropout", dict(kw, dropout_s=0.15)))
    worst_rest, worst_moving, outcomes = sweep(cases)
    # The charges must arrive, or the scenario tests nothing: a pursuer faster than the
    # robot always does, and so does a straight head-on charge.
    for label, kw in cases:
        if (kw["pursuit"] and kw["speed"] > kw["robot_speed"]) or (not kw["pursuit"] and label.startswith("x th=0 ")):
            assert outcomes[label].reached_cz, label
    reached = sum(o.reached_cz for o in outcomes.values())
    assert sum(o.stops for o in outcomes.values()) > 0
    with capsys.disabled():
        print(
            f"\n[ssm] {len(cases)} runs, {reached} reached C+Z; worst rest margin {worst_rest[0] * 1000:.1f} mm "
            f"({worst_rest[1]}); worst moving margin {worst_moving[0] * 1000:.1f} mm ({worst_moving[1]}); "
            f"recovered ruckig errors {sum(o.ruckig_errors for o in outcomes.values())}"
        )


def test_formula_alone_suffices_without_the_configured_reaction_slack():
    """With system_reaction_time_s = 0 the configured slack is gone: only the measured age,
    the loop period, ruckig's T_s/B_s and C + Z remain; the robot must still be at rest."""
    cfg = dataclasses.replace(CFG, system_reaction_time_s=0.0)
    for label, kw in list(adversarial_cases())[::3]:
        _check(label + " Tsys=0", simulate(**dict(kw, cfg=cfg)))


@pytest.mark.parametrize(
    "name, kw",
    [
        # Passing the cruising robot 1.4 m to the side, head-on at 2 m/s: closing at 4 m/s.
        (
            "pass-by",
            dict(
                theta=math.atan2(1.4, 1.5),
                elev=0.0,
                speed=2.0,
                robot_dir=(1, 0, 0),
                robot_speed=2.0,
                goal=(-5.0, 1.4, 0.3),
                start_distance=math.hypot(1.5, 1.4),
            ),
        ),
        # Standing 0.8 m behind a robot that moves away at full speed (speed ~0).
        (
            "behind",
            dict(
                theta=math.pi,
                elev=0.0,
                speed=1e-3,
                robot_dir=(1, 0, 0),
                robot_speed=2.0,
                goal=(0.0, 0.0, 0.3),
                start_distance=0.8,
            ),
        ),
        # Withdrawing at 2 m/s from 0.5 m, robot still.
        (
            "withdraw",
            dict(
                theta=0.0,
                elev=0.0,
                speed=-2.0,
                robot_dir=(0, 0, 0),
                robot_speed=0.0,
                goal=(0.0, 0.0, 0.3),
                start_distance=0.5,
            ),
        ),
    ],
)
def test_no_stop_while_the_human_stays_beyond_the_band(name, kw):
    o = simulate(**kw, t_end=1.0)
    assert o.stops == 0, name
    assert o.errors == 0


def test_pass_by_far_away_is_not_even_slowed():
    o = simulate(
        theta=math.atan2(2.0, 1.5),
        elev=0.0,
        speed=2.0,
        robot_dir=(1, 0, 0),
        robot_speed=2.0,
        goal=(-5.0, 2.0, 0.3),
        start_distance=2.5,
        t_end=1.0,
    )
    assert o.stops == 0 and o.slowed_periods == 0


if __name__ == "__main__":
    import time

    t0 = time.perf_counter()
    full = list(adversarial_cases(full=True))
    variants = []
    for label, kw in full[::2]:
        variants.append((label + " onset", dict(kw, onset_s=0.3)))
        variants.append((label + " dropout", dict(kw, dropout_s=0.15)))
    cfg0 = dataclasses.replace(CFG, system_reaction_time_s=0.0)
    tsys0 = [(label + " Tsys=0", dict(kw, cfg=cfg0)) for label, kw in full]
    print(f"C + Z_d + Z_r = {CZ:.2f} m; defaults otherwise: {CFG}")
    for name, cases in (("charges", full), ("onset + dropout", variants), ("system_reaction_time_s = 0", tsys0)):
        worst_rest, worst_moving, outcomes = sweep(cases)
        reached = sum(o.reached_cz for o in outcomes.values())
        stops = sum(o.stops > 0 for o in outcomes.values())
        recovered = sum(o.ruckig_errors for o in outcomes.values())
        print(
            f"{name}: {len(cases)} runs, {reached} reached C+Z, {stops} with a protective stop, "
            f"{recovered} recovered ruckig errors, 0 braking fallbacks"
        )
        print(f"  worst rest margin   {worst_rest[0] * 1000:7.1f} mm  ({worst_rest[1]})")
        print(f"  worst moving margin {worst_moving[0] * 1000:7.1f} mm  ({worst_moving[1]})")
    print(f"{time.perf_counter() - t0:.0f} s")
    sys.exit(0)
