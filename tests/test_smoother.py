"""The ruckig smoother: every output stream stays inside its limits, stops match ruckig's prediction.

Limit checks are made by an independent checker from finite differences of the output
positions, and from the reported velocities and accelerations; the smoother's own
bookkeeping (its mode) is never trusted to decide which limits apply.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, event, example, given, settings
from hypothesis import strategies as st
from limitcheck import check_stream

from bridges.motion.bench import measure_smoother_cost
from bridges.motion.limits import MotionLimits
from bridges.motion.smoother import (
    MIN_V_SCALE,
    MotionState,
    Smoother,
    SmootherMode,
    _fallback_brake_axis,
)
from bridges.motion.stopping import stop_from_speed

DT = 0.001
LIM = MotionLimits()
VMAX = np.array(LIM.max_velocity)
AMAX = np.array(LIM.max_acceleration)
JMAX = np.array(LIM.max_jerk)
AB = np.array(LIM.brake_acceleration)
JB = np.array(LIM.brake_jerk)

# How long after a braking event (brake(), v_scale below MIN_V_SCALE, or any decrease of
# v_scale) the braking limits may still be in use.  Worst case: shed from |v| = vmax with
# |a| = a_brake pushing the wrong way: ramp a to zero (a_b/j_b = 42 ms), change the velocity
# by at most v_pk = vmax + a_b^2/(2 j_b) = 2.52 m/s at a_b (101 ms), ramp again (42 ms):
# 185 ms on x/y, 180 ms on z.  250 ms leaves room for rounding to whole periods.
SETTLE_S = 0.25
SETTLE = int(round(SETTLE_S / DT))


# --------------------------------------------------------------------- the checker


class LimitChecker:
    """Collects an output stream (p, v, a per period) for ``limitcheck.check_stream``.

    Per sample the caller states whether the interval ending there may use the braking
    limits, and a velocity scale that must hold there (or None).
    """

    def __init__(self, dt: float = DT) -> None:
        self.dt = dt
        self.p: list[tuple] = []
        self.v: list[tuple] = []
        self.a: list[tuple] = []
        self.braking: list[bool] = []  # per sample k >= 1: interval (k-1, k) may use braking limits
        self.vcap: list[float | None] = []  # per sample: scaled velocity cap that must hold, or None

    def start(self, p, v, a) -> None:
        self.p.append(tuple(p))
        self.v.append(tuple(v))
        self.a.append(tuple(a))
        self.braking.append(True)
        self.vcap.append(None)

    def record(self, state, braking_allowed: bool, vcap: float | None) -> None:
        self.p.append(tuple(state.p))
        self.v.append(tuple(state.v))
        self.a.append(tuple(state.a))
        self.braking.append(braking_allowed)
        self.vcap.append(vcap)

    def check(self) -> None:
        check_stream(self.p, self.v, self.a, self.braking, self.dt, LIM, self.vcap)


def _constant_accel_stream(acc: float, n: int = 6, jump_at: int | None = None) -> LimitChecker:
    c = LimitChecker()
    c.start((0, 0, 0), (0, 0, 0), (acc, 0, 0))
    for k in range(1, n):
        t = k * DT
        x = 0.5 * acc * t * t + (1e-3 if jump_at is not None and k >= jump_at else 0.0)
        c.record(MotionState((x, 0, 0), (acc * t, 0, 0), (acc, 0, 0)), braking_allowed=False, vcap=None)
    return c


def test_checker_catches_violations():
    """The checker must fail on streams that break a limit, or passing it proves nothing."""
    _constant_accel_stream(10.0).check()  # within the normal 15 m/s^2
    with pytest.raises(AssertionError, match="acceleration"):
        _constant_accel_stream(20.0).check()  # above the normal limit
    with pytest.raises(AssertionError):
        _constant_accel_stream(10.0, jump_at=3).check()  # a 1 mm jump in position
    c = _constant_accel_stream(20.0)
    c.braking = [True] * len(c.braking)
    c.check()  # allowed under the braking limits
    # Jerk of 400 m/s^3 on x (normal limit 300), integrated exactly from rest.
    c, j = LimitChecker(), 400.0
    c.start((0, 0, 0), (0, 0, 0), (0, 0, 0))
    for k in range(1, 8):
        t = k * DT
        c.record(MotionState((j * t**3 / 6, 0, 0), (j * t**2 / 2, 0, 0), (j * t, 0, 0)), False, None)
    with pytest.raises(AssertionError, match="jerk"):
        c.check()


# --------------------------------------------------------------------- limits


@pytest.mark.parametrize(
    "kwargs, needle",
    [
        ({"max_velocity": (2.0, -1.0, 1.0)}, "max_velocity[y]"),
        ({"max_acceleration": (15.0, 15.0, math.nan)}, "max_acceleration[z]"),
        ({"max_jerk": (math.inf, 300.0, 200.0)}, "max_jerk[x]"),
        ({"brake_jerk": (600.0, 600.0, 0.0)}, "brake_jerk[z]"),
        ({"max_velocity": (2.0, 2.0)}, "max_velocity"),
        ({"brake_acceleration": (10.0, 25.0, 18.0)}, "brake_acceleration[x]"),
        ({"brake_jerk": (600.0, 100.0, 400.0)}, "brake_jerk[y]"),
    ],
)
def test_limits_refuse_bad_values_naming_the_field(kwargs, needle):
    with pytest.raises(ValueError, match=re.escape(needle)):
        MotionLimits(**kwargs)


def test_limit_defaults_cover_a_human_like_reach():
    # Minimum-jerk reach of 0.4 m in 0.5 s: peaks 1.875 D/T, 5.77 D/T^2, 60 D/T^3.
    d, t = 0.4, 0.5
    assert 1.875 * d / t <= min(LIM.max_velocity[:2])
    assert 5.774 * d / t**2 <= min(LIM.max_acceleration[:2])
    assert 60 * d / t**3 <= min(LIM.max_jerk[:2])
    assert MotionLimits(max_velocity=[1, 2, 3]).max_velocity == (1.0, 2.0, 3.0)


# --------------------------------------------------------------------- property test

coord = st.floats(-1.5, 1.5, allow_nan=False)
position = st.tuples(coord, coord, st.floats(-0.5, 1.0))
# Beyond the velocity limits on purpose: the smoother must clip, not fail.
velocity = st.tuples(st.floats(-2.5, 2.5), st.floats(-2.5, 2.5), st.floats(-1.5, 1.5))
scale = st.one_of(
    st.just(0.0), st.just(1.0), st.floats(0.0, 1.0), st.sampled_from([1e-4, MIN_V_SCALE, 2e-3, 0.05, 0.3])
)
segment = st.one_of(
    st.tuples(st.just("hold"), st.integers(1, 150), position, velocity, scale),
    st.tuples(st.just("ramp"), st.integers(2, 120), position, velocity, scale, scale),
    st.tuples(st.just("jitter"), st.integers(2, 60), position, velocity, scale),
    st.tuples(st.just("brake"), st.integers(1, 200)),
    st.tuples(st.just("garbage"), st.sampled_from(["p", "v", "s"]), st.sampled_from([math.nan, math.inf, -math.inf])),
)


def _run_stream(segments, start_p=(0.0, 0.0, 0.2)):
    """Drive a smoother through ``segments``; check every output with LimitChecker."""
    sm = Smoother(LIM, DT)
    sm.reset(start_p)
    chk = LimitChecker()
    chk.start(*sm.state)
    last_event = 0  # index of the last braking event (sample index)
    zero_run = 0  # consecutive braking periods (brake() or v_scale < MIN_V_SCALE)
    prev_s = 1.0
    k = 0
    modes_seen: set[SmootherMode] = set()

    def one(kind_brake: bool, target=None, tv=None, s=1.0):
        nonlocal last_event, zero_run, prev_s, k
        k += 1
        braking_now = kind_brake or s < MIN_V_SCALE
        if braking_now or s < prev_s:
            last_event = k
        zero_run = zero_run + 1 if braking_now else 0
        state = sm.brake() if kind_brake else sm.step(target, tv, s)
        modes_seen.add(sm.mode)
        since = k - last_event
        cap = None
        if not braking_now and since >= SETTLE:
            cap = s
        if zero_run >= SETTLE:
            assert max(abs(x) for x in state.v) <= 1e-9, f"not at rest after {zero_run} braking periods"
        chk.record(state, braking_allowed=since < SETTLE, vcap=cap)
        if not kind_brake:
            prev_s = s

    for seg in segments:
        kind = seg[0]
        if kind == "hold":
            _, n, p, v, s = seg
            for _ in range(n):
                one(False, p, v, s)
        elif kind == "ramp":
            _, n, p, v, s0, s1 = seg
            for i in range(n):
                one(False, p, v, s0 + (s1 - s0) * i / (n - 1))
        elif kind == "jitter":
            # A new target every period, jumping around p: a noisy setpoint stream.
            _, n, p, v, s = seg
            for i in range(n):
                off = 0.05 * math.sin(1.7 * i) * ((-1) ** i)
                one(False, (p[0] + off, p[1] - off, p[2]), v, s)
        elif kind == "brake":
            for _ in range(seg[1]):
                one(True)
        else:
            _, which, bad = seg
            before = (sm.state, sm.mode, sm.error_count)
            args = {
                "p": ((bad, 0.0, 0.0), (0, 0, 0), 1.0),
                "v": ((0.0, 0.0, 0.0), (0.0, bad, 0.0), 1.0),
                "s": ((0.0, 0.0, 0.0), (0, 0, 0), bad),
            }[which]
            with pytest.raises(ValueError):
                sm.step(*args)
            assert (sm.state, sm.mode, sm.error_count) == before, "a rejected input changed the smoother"
    chk.check()
    assert sm.fallback_count == 0, sm.last_error
    return sm, modes_seen, k


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(segment, min_size=4, max_size=16), position)
# Found by hypothesis: a target velocity (1 m/s on y) beyond the scaled limit (0.59 m/s)
# near the target position, once made ruckig refuse the track input outright.
@example(
    segments=[("hold", 1, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0)] * 9
    + [
        ("hold", 40, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 1.0),
        ("jitter", 6, (0.0, 0.0, 0.0), (0.0, 1.0, 0.0), 0.29413813753115386),
    ],
    start=(0.0, 1.0, 0.0),
)
def test_random_setpoint_streams_stay_within_limits(segments, start):
    _, modes, periods = _run_stream(segments, start)
    event("periods: " + ("<200" if periods < 200 else "<1000" if periods < 1000 else ">=1000"))
    event("modes: " + ",".join(sorted(m.value for m in modes)))


def test_handpicked_stream_exercises_every_mode():
    """Jumps, full-speed cruise, 1->0->1 and 1->0.2 flips mid-motion, a ramp to zero, a stop."""
    far = (1.4, -1.2, 0.8)
    segs = [
        ("hold", 400, far, (0, 0, 0), 1.0),
        ("hold", 30, (-1.4, 1.2, 0.0), (2.5, -2.5, 1.5), 1.0),  # jump while at speed
        ("hold", 40, (-1.4, 1.2, 0.0), (0, 0, 0), 0.0),  # sudden 1 -> 0
        ("hold", 200, far, (0, 0, 0), 1.0),  # 0 -> 1 mid-brake
        ("hold", 60, far, (0, 0, 0), 0.2),  # sudden 1 -> 0.2 at speed
        ("ramp", 100, (-1.4, 1.2, 0.0), (0, 0, 0), 1.0, 0.0),
        ("brake", 250),
    ]
    sm, modes_seen, _ = _run_stream(segs)
    assert {SmootherMode.TRACK, SmootherMode.SHED, SmootherMode.BRAKE} <= modes_seen
    assert max(abs(x) for x in sm.state.v) <= 1e-12


# --------------------------------------------------------------------- rejection


@given(
    st.sampled_from(["target_p", "target_v", "v_scale"]),
    st.integers(0, 2),
    st.sampled_from([math.nan, math.inf, -math.inf]),
)
@settings(max_examples=40, deadline=None)
def test_non_finite_setpoints_are_rejected_before_ruckig(which, axis, bad):
    sm = Smoother(LIM, DT)
    sm.reset((0.1, 0.2, 0.3), (0.5, -0.5, 0.1))
    for _ in range(20):
        sm.step((1.0, 0.0, 0.3), (0, 0, 0), 1.0)
    before = (sm.state, sm.mode, sm.error_count)
    p, v, s = [1.0, 0.0, 0.3], [0.0, 0.0, 0.0], 1.0
    if which == "target_p":
        p[axis] = bad
    elif which == "target_v":
        v[axis] = bad
    else:
        s = bad
    with pytest.raises(ValueError, match=which):
        sm.step(p, v, s)
    assert (sm.state, sm.mode, sm.error_count) == before
    # ... and the smoother carries on from exactly where it was.
    after = sm.step((1.0, 0.0, 0.3), (0, 0, 0), 1.0)
    assert np.allclose(after.p, before[0].p, atol=VMAX.max() * DT)


def test_reset_refuses_states_outside_the_envelope():
    sm = Smoother(LIM, DT)
    with pytest.raises(ValueError, match="p must be finite"):
        sm.reset((math.nan, 0, 0))
    with pytest.raises(ValueError, match=r"v\[x\]"):
        sm.reset((0, 0, 0), (2.5, 0, 0))
    with pytest.raises(ValueError, match=r"a\[z\]"):
        sm.reset((0, 0, 0), (0, 0, 0), (0, 0, 19.0))
    with pytest.raises(ValueError, match="overshoot"):
        sm.reset((0, 0, 0), (2.0, 0, 0), (1.0, 0, 0))  # at the limit and still accelerating
    with pytest.raises(ValueError, match="dt"):
        Smoother(LIM, 0.0)


# --------------------------------------------------------------------- stops


def _cruise(sm: Smoother, direction, steps=600):
    """Drive at full speed towards a far target in ``direction``; returns the state."""
    d = np.asarray(direction, float)
    target = tuple(np.asarray(sm.state.p) + 50.0 * d / np.linalg.norm(d))
    for _ in range(steps):
        sm.step(target, (0, 0, 0), 1.0)
    return sm.state


def _brake_to_rest(sm: Smoother, max_steps=2000):
    path = [np.array(sm.state.p)]
    for n in range(1, max_steps + 1):
        s = sm.brake()
        path.append(np.array(s.p))
        if max(abs(x) for x in s.v) < 1e-12:
            return n, np.array(path)
    raise AssertionError("brake did not come to rest")


@pytest.mark.parametrize(
    "direction, straight",
    [
        ((1, 0, 0), True),
        ((0, -1, 0), True),
        ((0, 0, 1), True),
        ((1, 1, 0), True),
        ((1, -0.5, 0.3), False),
        ((-0.2, 1, -1), False),
    ],
)
def test_stop_from_full_speed_matches_ruckig_prediction(direction, straight):
    sm = Smoother(LIM, DT)
    sm.reset((0.0, 0.0, 0.0))
    state = _cruise(sm, direction)
    assert max(abs(v) / m for v, m in zip(state.v, LIM.max_velocity)) > 0.999, "not at full speed"
    pred = sm.stopping()
    assert pred.exact
    n, path = _brake_to_rest(sm)
    # Completes within ruckig's own stopping time plus one period.
    assert n * DT <= pred.time_s + DT + 1e-12
    assert n * DT >= pred.time_s - 1e-12
    # Ends where ruckig said, and B_s bounds every point of the way.
    assert np.allclose(path[-1], pred.stop_point, atol=1e-9)
    excursion = np.linalg.norm(path - path[0], axis=1).max()
    length = np.linalg.norm(np.diff(path, axis=0), axis=1).sum()
    assert excursion <= pred.distance_m + 1e-9
    if straight:
        assert length == pytest.approx(pred.distance_m, abs=1e-9)
    else:
        # Each axis stops monotonically from cruise, so the box corner is the stop point.
        assert pred.distance_m == pytest.approx(np.linalg.norm(path[-1] - path[0]), abs=1e-9)
        assert pred.distance_m <= length + 1e-9


def test_single_axis_stop_equals_the_closed_form():
    sm = Smoother(LIM, DT)
    for u in (0.1, 0.5, 1.0, 1.04, 1.5, 2.0):
        est = sm.stopping((0, 0, 0), (u, 0, 0), (0, 0, 0))
        t, b = stop_from_speed(u, LIM.brake_acceleration[0], LIM.brake_jerk[0])
        assert est.time_s == pytest.approx(t, rel=1e-9)
        assert est.distance_m == pytest.approx(b, rel=1e-9)


def _in_envelope(v, a) -> bool:
    return all(abs(v[i] + a[i] * abs(a[i]) / (2 * JB[i])) <= VMAX[i] for i in range(3))


@settings(max_examples=80, deadline=None)
@given(
    position,
    st.tuples(st.floats(-2, 2), st.floats(-2, 2), st.floats(-1.2, 1.2)),
    st.tuples(st.floats(-25, 25), st.floats(-25, 25), st.floats(-18, 18)),
)
def test_stopping_estimate_is_what_brake_does(p, v, a):
    """From any state in the envelope: brake() follows ruckig's stopping trajectory exactly."""
    assume(_in_envelope(v, a))
    sm = Smoother(LIM, DT)
    sm.reset(p, v, a)
    pred = sm.stopping()
    # Position-independent (guards the ruckig 0.19.4 extrema workaround).
    shifted = sm.stopping((p[0] + 7.0, p[1] - 3.0, p[2] + 1.0), v, a)
    assert shifted.time_s == pred.time_s and shifted.distance_m == pytest.approx(pred.distance_m, abs=1e-12)
    n, path = _brake_to_rest(sm)
    assert pred.time_s - 1e-12 <= n * DT <= pred.time_s + DT + 1e-12
    assert np.allclose(path[-1], pred.stop_point, atol=1e-9)
    assert np.linalg.norm(path - path[0], axis=1).max() <= pred.distance_m + 1e-9
    assert sm.error_count == 0


# --------------------------------------------------------------------- v_scale changes


def test_lowering_v_scale_at_full_speed_sheds_then_tracks():
    sm = Smoother(LIM, DT)
    sm.reset((0, 0, 0))
    _cruise(sm, (1, 0, 0))
    chk = LimitChecker()
    chk.start(*sm.state)
    speeds, modes = [], []
    for k in range(400):
        s = sm.step((50.0, 0.0, 0.0), (0, 0, 0), 0.3)
        speeds.append(abs(s.v[0]))
        modes.append(sm.mode)
        chk.record(s, braking_allowed=k < SETTLE, vcap=0.3 if k >= SETTLE else None)
    chk.check()
    speeds = np.array(speeds)
    # Sheds without ever speeding up, at the braking limits (faster than the normal ones could).
    assert np.all((np.diff(speeds) <= 1e-12) | (speeds[1:] <= 0.6 * (1 + 1e-9)))
    # Under the new cap faster than the normal limits could get there (0.143 s; the
    # braking limits take 0.098 s): judged from the speeds alone, whatever the mode says.
    n_under = int(np.argmax(speeds <= 0.6 * (1 + 1e-5)))
    t_normal = (2.0 - 0.6) / LIM.max_acceleration[0] + LIM.max_acceleration[0] / LIM.max_jerk[0]
    t_brake = (2.0 - 0.6) / LIM.brake_acceleration[0] + LIM.brake_acceleration[0] / LIM.brake_jerk[0]
    assert n_under * DT <= t_brake + DT < t_normal
    assert modes[0] is SmootherMode.SHED and modes[-1] is SmootherMode.TRACK
    assert speeds[-1] == pytest.approx(0.6, rel=1e-5)
    assert sm.error_count == 0


def test_zero_then_one_mid_brake_resumes_without_breaking_limits():
    sm = Smoother(LIM, DT)
    sm.reset((0, 0, 0))
    _cruise(sm, (1, 1, 0.5))
    chk = LimitChecker()
    chk.start(*sm.state)
    for _ in range(60):  # braking hard: |a| reaches brake_acceleration, above max_acceleration
        chk.record(sm.step((50, 50, 25), (0, 0, 0), 0.0), True, None)
    assert abs(sm.state.a[0]) > LIM.max_acceleration[0]
    modes = []
    for k in range(400):
        chk.record(sm.step((50, 50, 25), (0, 0, 0), 1.0), k < SETTLE, None)
        modes.append(sm.mode)
    chk.check()
    assert modes[0] is SmootherMode.SHED and modes[-1] is SmootherMode.TRACK
    assert sm.error_count == 0


# --------------------------------------------------------------------- failures


def test_ruckig_failure_brakes_continuously_and_is_counted():
    """ruckig 0.19.4 fails on a target 1e6 m away; the smoother must brake, not jump or raise."""
    sm = Smoother(LIM, DT)
    sm.reset((0, 0, 0))
    _cruise(sm, (1, 0.5, 0.2), steps=300)
    chk = LimitChecker()
    chk.start(*sm.state)
    for _k in range(200):
        chk.record(sm.step((1e6, 0.0, 0.0), (0, 0, 0), 1.0), True, None)
        assert sm.mode is SmootherMode.BRAKE
    chk.check()
    assert sm.fallback_count >= 1 and "track" in sm.last_error
    assert max(abs(x) for x in sm.state.v) <= 1e-12
    errors = sm.error_count
    for _ in range(50):
        sm.step((0.0, 0.0, 0.0), (0, 0, 0), 1.0)
    assert sm.mode is SmootherMode.TRACK and sm.error_count == errors
    assert np.linalg.norm(sm.state.v) > 0.1  # moving again, towards a sane target


# Mid-motion states that ruckig's own trajectories reached, an ulp or two beyond the
# heading limit (v + a|a|/(2 max_jerk) = scaled max_velocity, at the end of an
# acceleration phase), on which ruckig 0.19.4 fails when handed them as they are: it
# prepends a degenerate brake profile and then cannot plan from the brake's end.
_EDGE_STATES = {
    # "error in step 2 in dof: 0 for t sync", caught by the closed-loop scenario test.
    "time sync": dict(
        p=(1.0168096708642225, 1.0168096708642225, 0.6011478955448486),
        v=(1.9869332144458742, 1.9869332144458742, 0.5290182771258802),
        a=(2.8000127379130983, 2.8000127379130983, -1.1240565383040209),
        target_p=(1.2291766022900146, 1.2291766022900146, 0.6687529806870044),
        target_v=(0.6917144638660746, 0.6917144638660746, 0.20751433915982237),
        v_scale=1.0,
    ),
    # "error in step 1, dof: 1", synchronised or not: a scaled limit, heading to -vmax,
    # a target velocity (1 m/s, clipped to +vmax) at the opposite limit; found by
    # test_random_setpoint_streams_stay_within_limits.
    "step 1": dict(
        p=(-2.4e-06, 0.9954437869702981, 0.0),
        v=(-0.0012, -0.3035954662929626, 0.0),
        a=(0.0, -13.0693720301171, 0.0),
        target_p=(-0.03992435563117452, 0.03992435563117452, 0.0),
        target_v=(0.0, 1.0, 0.0),
        v_scale=0.29413813753115386,
    ),
}


@pytest.mark.parametrize("case", sorted(_EDGE_STATES))
def test_states_an_ulp_beyond_the_limits_are_tracked_without_ruckig_errors(case):
    import ruckig

    c = _EDGE_STATES[case]
    vmax = LIM.scaled_velocity(c["v_scale"])
    target_v = [max(-m, min(m, v)) for v, m in zip(c["target_v"], vmax)]
    otg, inp, out = ruckig.Ruckig(3, DT), ruckig.InputParameter(3), ruckig.OutputParameter(3)
    inp.current_position, inp.current_velocity, inp.current_acceleration = c["p"], c["v"], c["a"]
    inp.target_position, inp.target_velocity = c["target_p"], target_v
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = vmax, LIM.max_acceleration, LIM.max_jerk
    try:
        plain_ok = otg.update(inp, out) >= 0
    except ruckig.RuckigError:
        plain_ok = False
    if plain_ok:
        pytest.skip("this ruckig no longer fails on the recorded input; record a new one")
    sm = Smoother(LIM, DT)
    sm.reset(c["p"], c["v"], c["a"])
    chk = LimitChecker()
    chk.start(*sm.state)
    chk.record(sm.step(c["target_p"], c["target_v"], c["v_scale"]), False, None)
    assert sm.error_count == 0 and sm.mode is SmootherMode.TRACK, sm.last_error
    for _ in range(100):
        chk.record(sm.step(c["target_p"], c["target_v"], c["v_scale"]), False, None)
    chk.check()
    assert sm.error_count == 0 and sm.fallback_count == 0, sm.last_error


class _SyncRefusingRuckig:
    """A Ruckig that refuses its first time-synchronised calculation, the way 0.19.4's step 2 can."""

    def __init__(self, dt: float) -> None:
        import ruckig

        self._ruckig = ruckig
        self._otg = ruckig.Ruckig(3, dt)
        self.refused = 0

    def update(self, inp, out):
        if inp.synchronization == self._ruckig.Synchronization.Time and not self.refused:
            self.refused += 1
            raise self._ruckig.RuckigError("[ruckig] error in step 2 in dof: 0 for t sync: (injected)")
        return self._otg.update(inp, out)

    def reset(self) -> None:
        self._otg.reset()


def test_time_sync_failure_is_retried_unsynchronised_not_braked():
    c = _EDGE_STATES["time sync"]
    sm = Smoother(LIM, DT)
    sm.reset(c["p"], c["v"], c["a"])
    sm._otg = flaky = _SyncRefusingRuckig(DT)
    chk = LimitChecker()
    chk.start(*sm.state)
    chk.record(sm.step(c["target_p"], c["target_v"], 1.0), False, None)
    assert flaky.refused == 1
    assert sm.error_count == 1 and sm.fallback_count == 0 and sm.mode is SmootherMode.TRACK
    assert "t sync" in sm.last_error
    for _ in range(100):  # and carries on synchronised
        chk.record(sm.step(c["target_p"], c["target_v"], 1.0), False, None)
    chk.check()
    assert sm.error_count == 1 and sm.fallback_count == 0


@settings(max_examples=100, deadline=None)
@given(st.floats(-2, 2), st.floats(-25, 25), st.sampled_from([0, 2]))
def test_last_resort_brake_respects_limits_and_stops(v0, a0, axis):
    amax, jmax = float(AB[axis]), float(JB[axis])
    a0 = max(-amax, min(amax, a0))
    p, v, a = 0.0, v0, a0
    ps, vs, as_ = [p], [v], [a]
    for _ in range(1000):
        p, v, a = _fallback_brake_axis(p, v, a, amax, jmax, DT)
        ps.append(p)
        vs.append(v)
        as_.append(a)
        if v == 0.0 and a == 0.0:
            break
    assert v == 0.0 and a == 0.0, "did not stop"
    as_ = np.array(as_)
    assert np.all(np.abs(as_) <= amax + 1e-9)
    assert np.all(np.abs(np.diff(as_)) / DT <= jmax * (1 + 1e-9))
    t_opt, _ = stop_from_speed(abs(v0) + a0 * a0 / (2 * jmax), amax, jmax)
    assert len(ps) * DT <= t_opt + abs(a0) / jmax + 0.05


def test_step_cost_measurement_runs():
    cost = measure_smoother_cost(n=300)
    assert set(cost) >= {"stopping", "monitor", "step", "total", "periods_per_state"}
    assert 0 < cost["total"]["median_us"] <= cost["total"]["p99_us"]
