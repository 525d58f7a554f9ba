"""The bridge core: the command stream stays within the limits whatever arrives, the guards,
the watchdog, SSM through the core, solo mode.

Limits are checked by an independent checker from the command stream alone (finite
differences of positions, and the reported velocities and accelerations).  Which limits
apply is decided from the reported command (its mode and v_scale), never from the
bridge's internals; the braking limits are the bound within SETTLE_S of any stop or
lowering of v_scale, the normal limits elsewhere.
"""

from __future__ import annotations

import dataclasses
import math
import random

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from limitcheck import check_stream

from bridges.motion.bench import measure_step_cost
from bridges.motion.bridge import (
    WALL_EPS_M,
    BridgeConfig,
    BridgeCore,
    Command,
    Mode,
)
from bridges.motion.limits import MotionLimits
from bridges.motion.separation import SeparationConfig
from bridges.motion.smoother import Smoother
from bridges.motion.stopping import stop_from_speed, stoppable_speed
from papac_net.config import ConfigError, load_toml

DT = 0.001
T0 = 1000.0  # the monotonic clock is not 0 at start; nothing may assume it is
LIM = MotionLimits()
SSM = SeparationConfig()
CFG = BridgeConfig()
SOLO = dataclasses.replace(CFG, require_human=False)
VMAX, AMAX, JMAX = np.array(LIM.max_velocity), np.array(LIM.max_acceleration), np.array(LIM.max_jerk)
AB, JB = np.array(LIM.brake_acceleration), np.array(LIM.brake_jerk)
CZ = SSM.intrusion_distance_m + SSM.human_uncertainty_m + SSM.robot_uncertainty_m
STOPS = (Mode.PROTECTIVE_STOP, Mode.WATCHDOG_STOP)
WS_LO, WS_HI = np.array(CFG.workspace_min), np.array(CFG.workspace_max)

# After a stop or a lowering of v_scale the smoother may use the braking limits until the
# hand is at rest or feasible under the normal limits again.  Worst case (shedding from
# full speed with the braking deceleration pushing the wrong way) takes 0.185 s, see
# tests/test_smoother.py; 0.25 s leaves room for whole periods.
SETTLE_S = 0.25
SETTLE = int(round(SETTLE_S / DT))

# How far the command may pass a workspace wall: the stop point moves by one period's worth
# before the workspace guard brakes (about v dt + T_s a_max dt = 2 + 1.8 mm at the limits),
# plus the overshoot of an axis whose braking velocity reverses.  Measured: 0.2 mm in the
# wall tests, 2.3 mm worst over 8 500 offline runs of the property test.
WALL_TOL_M = 0.005


# --------------------------------------------------------------------- the checker


class StreamChecker:
    """Collects a command stream for ``limitcheck.check_stream``, marking the intervals
    that may use the braking limits (within SETTLE periods of a stop, a drop of v_scale
    or a ruckig failure answered by braking)."""

    def __init__(self, first: Command) -> None:
        self.p, self.v, self.a = [first.p], [first.v], [first.a]
        self.braking = [True]
        self._since_event = SETTLE
        self._prev_scale = first.v_scale

    def add(self, cmd: Command, fallback: bool = False) -> None:
        # An interval may use the braking limits if it is within SETTLE periods of a stop,
        # of a drop of v_scale, or of a ruckig failure answered by braking.
        if cmd.mode in STOPS or cmd.v_scale < self._prev_scale or fallback:
            self._since_event = 0
        else:
            self._since_event += 1
        self._prev_scale = cmd.v_scale
        self.p.append(cmd.p)
        self.v.append(cmd.v)
        self.a.append(cmd.a)
        self.braking.append(self._since_event < SETTLE)

    def check(self) -> None:
        check_stream(self.p, self.v, self.a, self.braking, DT, LIM)


def _cmd(p, v=(0.0, 0.0, 0.0), a=(0.0, 0.0, 0.0), mode=Mode.TRACKING, s=1.0) -> Command:
    return Command(tuple(p), tuple(v), tuple(a), mode, s, math.inf, 0.0, False, "")


def test_checker_catches_violations():
    """The checker must fail on streams that break a limit, or passing it proves nothing."""

    def accel(acc, n=6, mode=Mode.TRACKING, jump_at=None, s=1.0):
        c = StreamChecker(_cmd((0, 0, 0), a=(acc, 0, 0)))
        for k in range(1, n):
            t = k * DT
            x = 0.5 * acc * t * t + (1e-3 if jump_at is not None and k >= jump_at else 0.0)
            c.add(_cmd((x, 0, 0), (acc * t, 0, 0), (acc, 0, 0), mode, s))
        return c

    c = accel(10.0)
    c.braking = [False] * len(c.braking)
    c.check()  # within the normal 15 m/s^2
    c = accel(20.0)
    c.braking = [False] * len(c.braking)
    with pytest.raises(AssertionError, match="acceleration"):
        c.check()  # above the normal limit
    accel(20.0, mode=Mode.PROTECTIVE_STOP).check()  # a stop may use the braking limits
    with pytest.raises(AssertionError, match="acceleration"):
        accel(30.0, mode=Mode.PROTECTIVE_STOP).check()  # ... but not more
    with pytest.raises(AssertionError):
        accel(10.0, jump_at=3).check()  # a 1 mm jump in position
    # The braking allowance follows a stop, a drop of v_scale or a fallback for SETTLE
    # periods, and then expires: tracking keeps the normal limits.
    c = StreamChecker(_cmd((0, 0, 0), mode=Mode.PROTECTIVE_STOP, s=0.0))
    c.add(_cmd((0, 0, 0), mode=Mode.PROTECTIVE_STOP, s=0.0))  # sample 1: a stop
    for k in range(4 * SETTLE):  # sample k + 2
        c.add(_cmd((0, 0, 0), s=1.0 if k < 300 else 0.5), fallback=(k == 700))
    b = c.braking
    assert b[1] and b[SETTLE] and not b[SETTLE + 1]
    assert not b[301] and b[302] and b[301 + SETTLE] and not b[302 + SETTLE]  # v_scale 1 -> 0.5 at 302
    assert not b[701] and b[702] and b[701 + SETTLE] and not b[702 + SETTLE]  # a fallback at 702
    # Jerk of 400 m/s^3 on x (normal limit 300, braking 600) right after a stop: allowed;
    # 700 is not.
    for j, ok in ((400.0, True), (700.0, False)):
        c = StreamChecker(_cmd((0, 0, 0), mode=Mode.WATCHDOG_STOP, s=0.0))
        for k in range(1, 8):
            t = k * DT
            c.add(_cmd((j * t**3 / 6, 0, 0), (j * t**2 / 2, 0, 0), (j * t, 0, 0), Mode.WATCHDOG_STOP, 0.0))
        if ok:
            c.check()
        else:
            with pytest.raises(AssertionError, match="jerk"):
                c.check()


# --------------------------------------------------------------------- config


@pytest.mark.parametrize(
    "kwargs, needle",
    [
        ({"rate_hz": 0.0}, "rate_hz"),
        ({"rate_hz": 5.0}, "rate_hz: must be >= 10"),
        ({"setpoint_timeout_s": math.nan}, "setpoint_timeout_s"),
        ({"jump_slack_m": -0.01}, "jump_slack_m"),
        ({"rebase_after_s": 0.0}, "rebase_after_s"),
        ({"tracker_timeout_s": math.inf}, "tracker_timeout_s"),
        ({"workspace_min": (0.0, 0.0)}, "workspace_min"),
        ({"workspace_max": (0.9, math.nan, 0.3)}, "workspace_max"),
        ({"workspace_min": (1.0, -0.1, 0.0)}, "workspace_min[x]"),
        ({"require_human": 1}, "require_human"),
        ({"held_lag_m": True}, "held_lag_m"),
    ],
)
def test_config_refuses_bad_values_naming_the_field(kwargs, needle):
    with pytest.raises(ValueError) as exc:
        BridgeConfig(**kwargs)
    assert needle in str(exc.value)


def test_config_loads_from_toml_and_core_checks_consistency(tmp_path):
    f = tmp_path / "bridge.toml"
    f.write_text("rate_hz = 500\nrequire_human = false\nworkspace_max = [0.8, 0.9, 0.25]\n")
    cfg = load_toml(BridgeConfig, f)
    assert (cfg.rate_hz, cfg.require_human, cfg.workspace_max, cfg.dt) == (500.0, False, (0.8, 0.9, 0.25), 0.002)
    assert cfg.setpoint_timeout_s == CFG.setpoint_timeout_s
    f.write_text("jump_slack_m = -1\n")
    with pytest.raises(ConfigError, match="jump_slack_m"):
        load_toml(BridgeConfig, f)
    # The monitor's period must be the bridge's (its reaction time and resume hold count periods).
    with pytest.raises(ValueError, match="loop_period_s"):
        BridgeCore(LIM, SSM, cfg, (0, 0.4, 0.1))
    BridgeCore(LIM, dataclasses.replace(SSM, loop_period_s=0.002), cfg, (0, 0.4, 0.1))
    for bad in ((0, math.nan, 0), (0, 0), "abc", None):
        with pytest.raises(ValueError, match="start_p"):
            BridgeCore(LIM, SSM, CFG, bad)


@pytest.mark.parametrize("axis", [0, 2])
def test_stoppable_speed_inverts_the_stopping_distance(axis):
    a, j = float(AMAX[axis]), float(JMAX[axis])
    assert stoppable_speed(0.0, a, j) == 0.0 and stoppable_speed(-1.0, a, j) == 0.0
    for d in (1e-6, 1e-3, 0.01, 0.03, 0.0375, 0.05, 0.2, 1.5):  # both branches (knee at 37.5 mm on x)
        u = stoppable_speed(d, a, j)
        assert stop_from_speed(u, a, j)[1] == pytest.approx(d, rel=1e-9)


# --------------------------------------------------------------------- helpers


def _core(cfg: BridgeConfig = SOLO, start=(0.0, 0.4, 0.1), ssm: SeparationConfig = SSM) -> BridgeCore:
    return BridgeCore(LIM, ssm, cfg, start)


def _speed(v) -> float:
    return math.sqrt(v[0] ** 2 + v[1] ** 2 + v[2] ** 2)


def _dist(p, q) -> float:
    return math.sqrt(sum((a - b) ** 2 for a, b in zip(p, q)))


# --------------------------------------------------------------------- property test

GARBAGE = [
    (math.nan, 0.0, 0.1),
    (0.0, math.inf, 0.1),
    (-math.inf, 0, 0),
    (1e300, 0.4, 0.1),
    (0.0, 0.4),
    (0.0, 0.4, 0.1, 0.0),
    None,
    "abc",
    ("0", "0.4", "0.1"),
    {"x": 1},
    (True, 0.4, 0.1),
    (10**400, 0, 0),
    (0.0, None, 0.1),
    3.0,
]
ws_point = st.tuples(st.floats(-0.9, 0.9), st.floats(-0.1, 0.95), st.floats(0.0, 0.3))
# A workspace point pushed out across one wall by more than the guard's rounding slack, up to 2 m.
outside_point = st.tuples(ws_point, st.integers(0, 2), st.booleans(), st.floats(2 * WALL_EPS_M, 2.0)).map(
    lambda t: tuple(
        (CFG.workspace_max[i] + t[3] if t[2] else CFG.workspace_min[i] - t[3]) if i == t[1] else t[0][i]
        for i in range(3)
    )
)
human_kind = st.sampled_from(["absent", "far", "near", "charging", "stale", "garbage"])
interval = st.integers(1, 20)  # periods between setpoints (1 kHz .. 50 Hz)
segment = st.one_of(
    # A smooth stream: sinusoids around a centre, clamped into the workspace (the
    # velocity is not: at the walls it points out, as a careless agent's would).
    st.tuples(
        st.just("smooth"),
        st.integers(50, 600),
        human_kind,
        interval,
        ws_point,
        st.tuples(st.floats(0, 0.4), st.floats(0, 0.4), st.floats(0, 0.15)),
        st.floats(0.5, 12.0),
    ),
    st.tuples(st.just("jump"), st.integers(1, 400), human_kind, interval, ws_point),  # a far stream; long ones re-base
    st.tuples(st.just("gap"), st.integers(0, 300), human_kind),
    st.tuples(
        st.just("garbage"),
        st.integers(1, 60),
        human_kind,
        interval,
        st.sampled_from(range(len(GARBAGE))),
        st.booleans(),
    ),
    st.tuples(st.just("outside"), st.integers(1, 60), human_kind, interval, outside_point),
    st.tuples(st.just("wild"), st.integers(1, 100), human_kind, interval, st.integers(0, 2**16)),
)


class Harness:
    """Drives a core period by period, records every command and checks it as it goes."""

    def __init__(self, core: BridgeCore) -> None:
        self.core = core
        self.k = 0
        self.checker = StreamChecker(core.last_command)
        self.commands: list[Command] = []
        self.offers = self.accepted = self.human_offers = self.human_accepted = 0
        self.last_accept = -math.inf
        self.human_seen = False
        self._fallbacks = 0

    @property
    def now(self) -> float:
        return T0 + self.k * DT

    def setpoint(self, p, v=(0.0, 0.0, 0.0)) -> bool:
        ok = self.core.offer_setpoint(self.now, p, v)
        assert ok is True or ok is False
        self.offers += 1
        self.accepted += ok
        if ok:
            self.last_accept = self.now
        return ok

    def human(self, p) -> bool:
        ok = self.core.offer_human(self.now, p)
        assert ok is True or ok is False
        self.human_offers += 1
        self.human_accepted += ok
        self.human_seen |= ok
        return ok

    def step(self) -> Command:
        cmd = self.core.step(self.now)
        fb = self.core.counters["ruckig_fallbacks"]
        self.checker.add(cmd, fallback=fb > self._fallbacks)
        self._fallbacks = fb
        self.commands.append(cmd)
        # Invariants of every period, from the contract alone.
        if cmd.mode in STOPS:
            assert cmd.held and cmd.v_scale == 0.0
        if self.now - self.last_accept > self.core.config.setpoint_timeout_s + 1e-9:
            assert cmd.mode in STOPS, f"moving on a setpoint {self.now - self.last_accept:.3f} s old"
        if not self.human_seen:
            assert cmd.mode in (
                (Mode.TRACKING, Mode.WATCHDOG_STOP) if not self.core.config.require_human else (Mode.PROTECTIVE_STOP,)
            )
        self.k += 1
        return cmd


def _run_random(segments, require_human: bool, start) -> Harness:
    h = Harness(_core(dataclasses.replace(CFG, require_human=require_human), start))
    for seg in segments:
        kind, n, hk = seg[0], seg[1], seg[2]
        p_cmd = h.core.last_command.p
        rng = random.Random(seg[4] if kind == "wild" else n)
        h_start = (p_cmd[0] + 1.0, p_cmd[1], p_cmd[2])  # charging: from 1 m, at 2 m/s
        hpos = h_start
        for i in range(n):
            if kind != "gap" and i % seg[3] == 0:
                if kind == "smooth":
                    _, _, _, _, c, amp, w = seg
                    t = i * DT
                    p = [c[j] + amp[j] * math.sin(w * t + j) for j in range(3)]
                    p = [min(max(x, lo), hi) for x, lo, hi in zip(p, CFG.workspace_min, CFG.workspace_max)]
                    h.setpoint(p, [amp[j] * w * math.cos(w * t + j) for j in range(3)])
                elif kind == "jump":
                    h.setpoint(seg[4], (0.0, 0.0, 0.0))
                elif kind == "garbage":
                    bad = GARBAGE[seg[4]]
                    ok = h.setpoint(bad, (0, 0, 0)) if seg[5] else h.setpoint((0.0, 0.4, 0.1), bad)
                    # A huge but finite velocity is a hint like any other (clipped); the rest is refused.
                    assert not ok or (not seg[5] and bad == (1e300, 0.4, 0.1))
                elif kind == "outside":
                    assert not h.setpoint(seg[4])
                else:  # wild: anywhere in the workspace, no consistency
                    h.setpoint(
                        (rng.uniform(-0.9, 0.9), rng.uniform(-0.1, 0.95), rng.uniform(0.0, 0.3)),
                        (rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-3, 3)),
                    )
            if i % 8 == 0:
                p_cmd = h.core.last_command.p
                if hk == "far":
                    h.human((0.0, 2.9, 0.1))
                elif hk == "near":
                    h.human((p_cmd[0] + 0.3, p_cmd[1], p_cmd[2]))
                elif hk == "stale" and i == 0:
                    h.human(p_cmd)
                elif hk == "garbage":
                    assert not h.human(GARBAGE[(i // 8) % len(GARBAGE)])
            if hk == "charging":
                w = [a - b for a, b in zip(h.core.last_command.p, hpos)]
                d = _speed(w)
                if d > 1e-6:
                    hpos = tuple(x + 2.0 * DT * y / d for x, y in zip(hpos, w))
                if i % 8 == 0:
                    h.human(hpos)
            h.step()
    return h


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(segment, min_size=3, max_size=10), st.booleans(), st.booleans(), ws_point)
def test_random_input_streams_keep_the_command_within_limits(segments, require_human, warm_up, start):
    if warm_up:  # get past the start-up hold into motion first, so that later segments interrupt it
        segments = [("smooth", 600, "far", 8, start, (0.3, 0.3, 0.1), 4.0), *segments]
    h = _run_random(segments, require_human, start)
    h.checker.check()
    p = np.array(h.checker.p)
    over = np.maximum(WS_LO - p, p - WS_HI).max()
    assert over <= WALL_TOL_M, f"command {over * 1000:.2f} mm outside the workspace"
    c = h.core.counters
    rejected = sum(v for k, v in c.items() if k.startswith("rejected_"))
    assert c["setpoints_accepted"] == h.accepted and c["setpoints_accepted"] + rejected == h.offers
    h_rej = sum(v for k, v in c.items() if k.startswith("human_rejected_"))
    assert c["human_accepted"] == h.human_accepted and c["human_accepted"] + h_rej == h.human_offers
    assert c["periods"] == h.k == sum(c[f"periods_{m.value}"] for m in Mode)
    assert c["step_errors"] == 0, h.core.last_error
    event("modes: " + ",".join(sorted({m.mode.value for m in h.commands})))
    event(f"rebases: {min(c['rebases'], 2)}, wall brakes: {min(c['workspace_brakes'], 2)}")
    event(f"over the wall (mm): {max(over, 0) * 1000:.1f}")


def test_handpicked_stream_exercises_every_mode_and_guard():
    segs = [
        ("smooth", 700, "far", 8, (0.0, 0.4, 0.1), (0.4, 0.3, 0.1), 5.0),
        ("smooth", 300, "charging", 8, (0.0, 0.4, 0.1), (0.4, 0.3, 0.1), 5.0),
        ("gap", 300, "absent"),
        ("smooth", 900, "far", 8, (0.5, 0.4, 0.05), (0.4, 0.3, 0.1), 9.0),  # walls, with outward velocity
        ("jump", 400, "far", 8, (-0.7, 0.1, 0.2)),
        ("garbage", 120, "garbage", 3, 0, True),
        ("outside", 30, "far", 3, (2.0, 0.4, 0.1)),
        ("smooth", 300, "stale", 8, (0.0, 0.4, 0.1), (0.4, 0.3, 0.1), 5.0),
        ("wild", 100, "far", 5, 7),
    ]
    h = _run_random(segs, True, (0.0, 0.4, 0.1))
    h.checker.check()
    c = h.core.counters
    assert {m.mode for m in h.commands} == set(Mode)
    for name in (
        "protective_stops",
        "watchdog_stops",
        "rebases",
        "rejected_jump",
        "rejected_workspace",
        "rejected_non_finite",
        "human_rejected_malformed",
    ):
        assert c[name] >= 1, name


# --------------------------------------------------------------------- watchdog


@pytest.mark.parametrize("with_human", [False, True])
def test_watchdog_stops_holds_and_resumes(with_human):
    cfg = CFG if with_human else SOLO
    h = Harness(_core(cfg, start=(-0.8, 0.3, 0.1)))
    far = (0.0, 2.9, 0.1)
    # A stream at 1.5 m/s along x (after the start-up hold when a human is required).
    t_move = 0.6 if with_human else 0.0
    last_sp = None
    while h.now - T0 < t_move + 0.5:
        if h.k % 8 == 0:
            if with_human:
                h.human(far)
            x = -0.8 + 1.5 * max(h.now - T0 - t_move, 0.0)
            last_sp = (x, 0.3, 0.1)
            h.setpoint(last_sp, (1.5 if h.now - T0 >= t_move else 0.0, 0.0, 0.0))
        cmd = h.step()
    assert cmd.mode is Mode.TRACKING and abs(cmd.v[0]) > 1.0
    t_last = h.last_accept
    # The stream stops.  Until the timeout the hand carries on; then it brakes.
    while True:
        if with_human and h.k % 8 == 0:
            h.human(far)
        before = h.core.last_command
        cmd = h.step()
        if cmd.mode is not Mode.TRACKING:
            break
    assert cmd.mode is Mode.WATCHDOG_STOP and cmd.held
    tripped = h.now - DT
    # The first period whose setpoint is older than the timeout (to rounding of the clock).
    assert CFG.setpoint_timeout_s - 1e-9 < tripped - t_last <= CFG.setpoint_timeout_s + DT + 1e-9
    stop = Smoother(LIM, DT).stopping(before.p, before.v, before.a)  # ruckig's stop from where it tripped
    periods = 1
    while _speed(cmd.v) >= 1e-6:
        if with_human and h.k % 8 == 0:
            h.human(far)
        cmd = h.step()
        periods += 1
        assert cmd.mode is Mode.WATCHDOG_STOP
    assert periods * DT <= stop.time_s + DT + 1e-9
    assert _dist(cmd.p, stop.stop_point) < 1e-6
    rest = cmd.p
    for _ in range(1000):  # holds while nothing comes
        if with_human and h.k % 8 == 0:
            h.human(far)
        cmd = h.step()
        assert cmd.mode is Mode.WATCHDOG_STOP and _dist(cmd.p, rest) < 1e-12 and _speed(cmd.v) < 1e-12
    assert h.core.counters["watchdog_stops"] == 1
    # Fresh setpoints: tracks again, from rest, to the latest one.
    goal = (0.2, 0.5, 0.2)
    for i in range(1500):
        if i % 8 == 0:
            if with_human:
                h.human(far)
            h.setpoint(goal)
        cmd = h.step()
        assert cmd.mode is Mode.TRACKING
    assert _dist(cmd.p, goal) < 1e-9 and _speed(cmd.v) < 1e-9
    h.checker.check()


# --------------------------------------------------------------------- guards


def test_rejected_setpoints_are_counted_and_do_not_move_the_command():
    """Two cores fed the same stream; one also gets garbage, outside and jump setpoints (and
    garbage human samples, which must not end its solo mode): their commands are identical."""
    a, b = Harness(_core()), Harness(_core())
    bad = {
        "rejected_non_finite": [(math.nan, 0.4, 0.1), (0.0, math.inf, 0.1)],
        "rejected_workspace": [(0.0, 0.4, -0.01), (0.95, 0.4, 0.1), (0.0, 1.2, 0.1)],
        "rejected_jump": [(0.6, 0.4, 0.1), (-0.5, 0.9, 0.3)],
        "rejected_malformed": [None, (0.0, 0.4), "0,0.4,0.1"],
    }
    extra = [(reason, p) for reason, ps in bad.items() for p in ps]
    for k in range(1500):
        t = k * DT
        if k % 8 == 0:
            p, v = (
                (0.3 * math.sin(4 * t), 0.4, 0.1 + 0.05 * math.sin(6 * t)),
                (1.2 * math.cos(4 * t), 0.0, 0.3 * math.cos(6 * t)),
            )
            a.setpoint(p, v)
            b.setpoint(p, v)
        if k % 8 == 4 and k // 8 < 2 * len(extra):
            _, bad_p = extra[(k // 8) % len(extra)]
            assert not b.setpoint(bad_p, (0.0, 0.0, 0.0))
            assert not b.human((math.nan, 0.0, 0.0)) and not b.human((50.0, 0.0, 0.0))
            assert not b.setpoint((0.0, 0.4, 0.1), (math.nan, 0.0, 0.0))  # a good p with a bad v
        assert a.step() == b.step()
    assert b.core.solo
    cb = b.core.counters
    for reason, ps in bad.items():
        assert cb[reason] == 2 * len(ps) + (2 * len(extra) if reason == "rejected_non_finite" else 0), reason
    assert cb["human_rejected_non_finite"] == cb["human_rejected_box"] == 2 * len(extra)
    assert cb["rebases"] == 0 and a.core.counters["setpoints_accepted"] == cb["setpoints_accepted"]
    a.checker.check()


def test_persistent_far_stream_rebases_and_the_approach_stays_within_limits():
    h = Harness(_core(start=(-0.5, 0.3, 0.05)))
    old, new = (-0.5, 0.3, 0.05), (0.4, 0.6, 0.15)  # 0.9 m apart on x: a jump for 0.44 s
    for _ in range(500):
        if h.k % 8 == 0:
            h.setpoint(old)
        h.step()
    t_switch = h.now
    rebased_at = None
    for _ in range(1500):
        if h.k % 8 == 0:
            ok = h.setpoint(new)
            if ok and rebased_at is None:
                rebased_at = h.now
            elif not ok:
                assert h.core.counters["rebases"] == 0
        h.step()
    c = h.core.counters
    assert c["rebases"] == 1
    assert CFG.rebase_after_s <= rebased_at - t_switch + 0.5 * DT <= CFG.rebase_after_s + 8 * DT
    assert c["rejected_jump"] == math.ceil((CFG.rebase_after_s - 0.5 * DT) / (8 * DT))
    assert c["watchdog_stops"] == 1  # no accepted setpoint for 0.2 s: the hand was held meanwhile
    cmd = h.commands[-1]
    assert cmd.mode is Mode.TRACKING and _dist(cmd.p, new) < 1e-9
    h.checker.check()


def test_inconsistent_far_points_never_rebase():
    h = Harness(_core(start=(-0.8, 0.3, 0.1)))
    for _ in range(300):
        if h.k % 8 == 0:
            h.setpoint((-0.8, 0.3, 0.1))
        h.step()
    # Alternating between two far points 0.5 m apart: never a self-consistent stream.  Both
    # stay jumps for (1.6 - 0.02) / 2 = 0.79 s after the last accepted setpoint.
    for i in range(70):  # 0.56 s
        assert not h.setpoint((0.8, 0.3 + 0.5 * (i % 2), 0.1))
        for _ in range(8):
            h.step()
    assert h.core.counters["rebases"] == 0 and h.core.counters["rejected_jump"] == 70
    assert _dist(h.commands[-1].p, (-0.8, 0.3, 0.1)) < 1e-9


# --------------------------------------------------------------------- workspace


def test_held_setpoint_heading_out_of_the_workspace_is_braked_at_the_wall():
    """A stream that ends at the table top moving down, and one that ends moving out along x:
    the hand carries on (ruckig extrapolates the setpoint's velocity) until the workspace
    guard brakes it at the wall, never the watchdog's 100 ms later."""
    # The last setpoints are 40 mm above the table at 0.5 m/s down, 150 mm from the x wall at
    # 1.5 m/s out: extrapolated for the watchdog's 100 ms, both would pass the wall.
    for stream, axis, wall, keep in (
        (lambda t: ((0.0, 0.4, 0.25 - 0.5 * t), (0.0, 0.0, -0.5)), 2, 0.0, lambda x: x >= 0.04),
        (lambda t: ((-0.75 + 1.5 * t, 0.4, 0.1), (1.5, 0.0, 0.0)), 0, 0.9, lambda x: x <= 0.75),
    ):
        h = Harness(_core(start=stream(0.0)[0]))
        for _ in range(1200):
            p, v = stream(h.k * DT)
            if h.k % 8 == 0 and keep(p[axis]):
                h.setpoint(p, v)
            h.step()
        h.checker.check()
        xs = np.array([c.p[axis] for c in h.commands])
        overrun = (wall - xs.min()) if wall == 0.0 else (xs.max() - wall)
        assert overrun <= WALL_TOL_M, f"axis {axis}: {overrun * 1000:.2f} mm beyond the wall"
        assert h.core.counters["workspace_brakes"] >= 1
        assert abs(xs[-1] - wall) < 0.01, "braked at the wall, not before it"
        assert _speed(h.commands[-1].v) < 1e-9


@pytest.mark.parametrize("axis, wall, v", [(0, 0.9, 1.5), (1, -0.1, -1.0), (2, 0.0, -0.8)])
def test_stream_clamped_at_a_wall_with_outward_velocity_is_reached_smoothly(axis, wall, v):
    """A careless agent: its position stops at the wall, its velocity still points out.  The
    target velocity is clipped to what can stop inside, so the hand arrives on the wall at
    rest while tracking, without the workspace guard having to brake."""
    start = [0.0, 0.4, 0.15]
    h = Harness(_core(start=tuple(start)))
    for _ in range(1500):
        t = h.k * DT
        p = list(start)
        p[axis] = min(max(start[axis] + v * t, CFG.workspace_min[axis]), CFG.workspace_max[axis])
        vel = [0.0, 0.0, 0.0]
        vel[axis] = v
        if h.k % 8 == 0:
            h.setpoint(p, vel)
        h.step()
    h.checker.check()
    assert h.core.counters["workspace_brakes"] == 0
    assert all(c.mode is Mode.TRACKING for c in h.commands)
    assert abs(h.commands[-1].p[axis] - wall) < 1e-9 and _speed(h.commands[-1].v) < 1e-9
    assert all((c.p[axis] - wall) * math.copysign(1.0, v) <= 1e-9 for c in h.commands), "past the wall"


def test_landing_on_the_table_is_smooth_and_never_below_it():
    """The agent lowers its hand exponentially onto the table top (z -> 0 with z' = -z/tau) while
    moving: the target velocity is clipped so that no wall brake is needed."""
    h = Harness(_core(start=(0.0, 0.4, 0.06)))
    for _ in range(1500):
        t = h.k * DT
        if h.k % 8 == 0:
            z = 0.06 * math.exp(-t / 0.04)
            h.setpoint((0.3 * math.sin(2 * t), 0.4, z), (0.6 * math.cos(2 * t), 0.0, -z / 0.04))
        h.step()
    h.checker.check()
    assert min(c.p[2] for c in h.commands) >= -1e-9
    assert h.core.counters["workspace_brakes"] == 0
    assert all(c.mode is Mode.TRACKING for c in h.commands)


def test_a_setpoint_on_the_table_to_rounding_is_taken_and_put_on_it():
    """A tool point read back from forward kinematics lies on the plane to rounding only
    (z = -3.9e-16 m measured on the Panda-like arm at rest): an agent re-anchored to it is
    followed from the first period, not held by the watchdog, and never sent below."""
    h = Harness(_core(start=(0.0, 0.4, 0.0)))
    assert h.setpoint((0.0, 0.4, -3.9e-16)) and h.setpoint((0.01, 0.4, -5e-7))
    for _ in range(400):
        if h.k % 8 == 0:
            assert h.setpoint((0.01 + 2e-4 * h.k, 0.4, -5e-7))
        h.step()
    assert h.commands[0].mode is Mode.TRACKING, h.commands[0]
    assert h.core.counters["rejected_workspace"] == 0
    assert min(c.p[2] for c in h.commands) >= 0.0
    assert h.commands[-1].p[0] > 0.05
    # Beyond rounding it is outside, as before: refused and counted.
    assert not h.setpoint((0.09, 0.4, -2 * WALL_EPS_M))
    assert h.core.counters["rejected_workspace"] == 1
    h.checker.check()


def test_a_hand_starting_outside_the_workspace_comes_in():
    h = Harness(_core(start=(0.0, 0.4, 0.45)))  # above the box: e.g. the arm's home pose
    for _ in range(1000):
        if h.k % 8 == 0:
            h.setpoint((0.1, 0.4, 0.1))
        h.step()
    assert h.core.counters["workspace_brakes"] == 0
    assert _dist(h.commands[-1].p, (0.1, 0.4, 0.1)) < 1e-9
    h.checker.check()


# --------------------------------------------------------------------- SSM through the core


# The slowed band these scenarios were laid out in (the default is narrower: docs/safety.md).
WIDE_BAND = dataclasses.replace(SSM, slow_band_m=0.15, slow_hysteresis_m=0.05)


def _charge(theta: float, speed: float, pursuit: bool, seed: int, latency: float = 0.03, t_end: float = 2.5):
    """A robot hand moving along +x at 1.2 m/s, a human hand charging at it from ``theta``.

    The human stands 1.4 m from the robot's start while the start-up hold passes and
    charges from t = 0.6 s, when the robot starts: along a straight line at the robot's
    start (``pursuit`` False) or re-aimed every 10 ms at the robot's current command.
    Tracker: 120 Hz, +-1 ms capture jitter, 5 % lost, delivered ``latency`` +-2 ms later;
    the bridge is configured with that latency's upper bound.  Returns (reached C + Z,
    list of violations, the harness).
    """
    rng = random.Random(seed)
    cfg = dataclasses.replace(CFG, tracker_latency_s=latency + 0.002)
    start = (-0.6, 0.4, 0.1)
    h = Harness(_core(cfg, start=start))
    u = (math.cos(theta), math.sin(theta), 0.0)
    human = tuple(start[i] + 1.4 * u[i] for i in range(3))
    hv = tuple(-speed * x for x in u)
    history = [(0.0, human)]
    deliveries = []  # (arrival, captured position)
    next_capture = 0.0
    reached, violations = False, []
    while h.now - T0 < t_end:
        t = h.now - T0
        while next_capture <= t:
            tc = next_capture + rng.uniform(-0.001, 0.001)
            if rng.random() > 0.05:
                past = [hp for (th, hp) in history if th <= tc]
                deliveries.append((tc + latency + rng.uniform(-0.002, 0.002), past[-1] if past else history[0][1]))
            next_capture += 1 / 120
        deliveries.sort()
        while deliveries and deliveries[0][0] <= t:
            h.human(deliveries.pop(0)[1])
        if h.k % 8 == 0:
            x = min(start[0] + 1.2 * max(t - 0.6, 0.0), 0.85)
            h.setpoint((x, start[1], start[2]), (1.2 if 0.6 <= t and x < 0.85 else 0.0, 0.0, 0.0))
        cmd = h.step()
        if t >= 0.6:
            if pursuit and h.k % 10 == 0:
                w = [a - b for a, b in zip(cmd.p, human)]
                hv = tuple(speed * x / _speed(w) for x in w)
            human = tuple(human[i] + hv[i] * DT for i in range(3))
        history.append((t + DT, human))
        sep = _dist(human, cmd.p)
        if sep <= CZ:
            reached = True
            if _speed(cmd.v) > 1e-6:
                violations.append((round(t, 3), round(sep, 3), _speed(cmd.v)))
            if sep < CZ - 0.05:
                break
    return reached, violations, h


@pytest.mark.parametrize("deg", [0, 60, 90, 135, 180, 270])
@pytest.mark.parametrize("speed", [1.0, 2.0])
def test_charging_human_finds_the_command_at_rest(deg, speed):
    for pursuit in (True, False):
        reached, violations, h = _charge(math.radians(deg), speed, pursuit, seed=deg)
        assert not violations, f"moving within C + Z_d + Z_r: {violations[:3]}"
        if pursuit and speed > 1.2 or (deg == 0 and not pursuit):
            assert reached, "the charge never arrived: the scenario tests nothing"
        if reached:
            assert h.core.counters["protective_stops"] >= 1
        h.checker.check()


def test_far_human_causes_no_stop():
    h = Harness(_core(CFG))
    rng = random.Random(1)
    for _ in range(3000):
        t = h.k * DT
        if h.k % 8 == 0:
            h.setpoint(
                (0.6 * math.sin(2.5 * t), 0.4 + 0.3 * math.sin(3.1 * t), 0.1),
                (1.5 * math.cos(2.5 * t), 0.93 * math.cos(3.1 * t), 0.0),
            )
            h.human((0.2 + rng.gauss(0, 0.002), 0.836 + 1.2 + rng.gauss(0, 0.002), 0.1))  # 1.2 m beyond side B
        h.step()
    c = h.core.counters
    hold = int(SSM.resume_hold_s / DT)
    assert all(cmd.mode is Mode.PROTECTIVE_STOP for cmd in h.commands[: hold - 1]), "start-up hold"
    assert all(cmd.mode is Mode.TRACKING and cmd.v_scale == 1.0 and not cmd.held for cmd in h.commands[hold + 8 :])
    assert c["protective_stops"] == 0 and c["watchdog_stops"] == 0
    assert max(_speed(cmd.v) for cmd in h.commands) > 1.0
    assert h.core.stats["min_separation_m"] > 1.0


def test_stale_human_slows_the_hand_then_stops_it():
    """Samples stop at 1.2 s (the human may now be anywhere within 2 m/s of where it was):
    the monitor's assumed-speed path cuts v_scale where fresh samples of the same still
    human allow full speed, and once the sample is too old the hand stops.  In WIDE_BAND:
    in the default's narrower band the slowing before the stop is too short to compare
    peak speeds by."""

    def run(stale: bool):
        h = Harness(_core(CFG, start=(-0.6, 0.2, 0.1), ssm=WIDE_BAND))
        last_sample = None
        out = []
        for _ in range(2500):
            t = h.k * DT
            if h.k % 8 == 0:
                h.setpoint((0.6 * math.sin(3 * t), 0.2, 0.1), (1.8 * math.cos(3 * t), 0.0, 0.0))
                if t < 1.2 or not stale:
                    h.human((0.0, 0.2 + CZ + 0.9, 0.1))
                    last_sample = h.now
            cmd = h.step()
            out.append((h.now - DT - last_sample + CFG.tracker_latency_s, cmd))
        h.checker.check()
        return out

    fresh, stale = run(False), run(True)
    window = [k for k, (age, _) in enumerate(stale) if SSM.stale_after_s + 0.002 < age < SSM.max_tracker_age_s]
    gone = [k for k, (age, _) in enumerate(stale) if age > SSM.max_tracker_age_s + 0.002]
    assert len(window) > 350 and len(gone) > 500
    assert all(fresh[k][1].mode is Mode.TRACKING and fresh[k][1].v_scale == 1.0 for k in window + gone)
    scales = [stale[k][1].v_scale for k in window]
    assert min(scales) < 0.5 and sum(scales) / len(scales) < 0.8
    assert any(stale[k][1].mode is Mode.SLOWED and stale[k][1].v_scale > 0.0 for k in window), "stale should slow first"

    def peak(run, ks):
        return max(_speed(run[k][1].v) for k in ks)

    assert peak(stale, window[100:]) < 0.8 * peak(fresh, window[100:])
    assert all(stale[k][1].mode is Mode.PROTECTIVE_STOP for k in gone)
    assert _speed(stale[-1][1].v) < 1e-12


# --------------------------------------------------------------------- solo and start-up


def test_solo_mode_tracks_at_full_speed_without_ssm():
    """require_human = false and no human ever: exactly what a bare smoother does at v_scale 1."""
    core, bare = _core(SOLO, start=(-0.8, 0.2, 0.1)), Smoother(LIM, DT)
    bare.reset((-0.8, 0.2, 0.1))
    goal = (0.8, 0.7, 0.2)
    peak = 0.0
    for k in range(1200):
        if k % 8 == 0:
            core.offer_setpoint(T0 + k * DT, goal)
        cmd = core.step(T0 + k * DT)
        assert (cmd.p, cmd.v, cmd.a) == tuple(bare.step(goal, (0, 0, 0), 1.0))
        assert cmd.mode is Mode.TRACKING and cmd.v_scale == 1.0 and cmd.separation_m == math.inf and cmd.s_p_m == 0.0
        peak = max(peak, abs(cmd.v[0]))
    assert peak == pytest.approx(LIM.max_velocity[0], rel=1e-6)
    # The first human sample ends solo mode for good: near the hand, it stops it at once.
    assert core.offer_human(T0 + 1.2, (0.8, 0.5, 0.2)) and not core.solo
    core.offer_setpoint(T0 + 1.2, (0.0, 0.4, 0.1))
    cmd = core.step(T0 + 1.2)
    assert cmd.mode is Mode.PROTECTIVE_STOP and cmd.separation_m == pytest.approx(0.2, abs=1e-6)
    assert cmd.s_p_m > cmd.separation_m


def test_solo_mode_first_human_far_away_does_not_interrupt():
    h = Harness(_core(SOLO, start=(-0.8, 0.2, 0.1)))
    for _ in range(1500):
        if h.k % 8 == 0:
            h.setpoint((0.6 * math.sin(3 * h.k * DT), 0.2, 0.1), (1.8 * math.cos(3 * h.k * DT), 0, 0))
            if h.k > 600:
                h.human((0.0, 2.5, 0.1))
        h.step()
    assert all(c.mode is Mode.TRACKING for c in h.commands)
    assert not h.core.solo and h.core.counters["protective_stops"] == 0
    assert h.commands[-1].separation_m < math.inf


def test_required_human_never_seen_means_no_motion():
    h = Harness(_core(CFG))
    for _ in range(1000):
        if h.k % 8 == 0:
            h.setpoint((0.5, 0.5, 0.2))
        cmd = h.step()
        assert cmd.mode is Mode.PROTECTIVE_STOP and cmd.held and cmd.p == (0.0, 0.4, 0.1)
        assert cmd.separation_m == math.inf and cmd.s_p_m == math.inf
    assert h.core.counters["protective_stops"] == 0  # the start-up hold is not an event


def test_held_while_slowed_means_lagging_the_setpoint():
    """A human standing near the path: SLOWED; held exactly while the hand lags the setpoint
    by > held_lag_m (in WIDE_BAND, so that the hand is slowed long enough to fall behind;
    the human ahead of where the hand passes it, so that the hand's travel approaches them
    for long enough: only that part counts in the band, ``slowed_scale``)."""
    h = Harness(_core(CFG, start=(-0.6, 0.3, 0.1), ssm=WIDE_BAND))
    slowed = []
    for _ in range(2500):
        t = h.k * DT
        if h.k % 8 == 0:
            h.setpoint((min(-0.6 + 1.0 * max(t - 0.6, 0.0), 0.6), 0.3, 0.1), (1.0 if 0.6 < t < 1.8 else 0.0, 0, 0))
            h.human((0.2, 0.3 + CZ + 0.1, 0.1))  # S_p grows with C + Z_d + Z_r: keep the geometry
        cmd = h.step()
        if cmd.mode is Mode.SLOWED:
            slowed.append((cmd, _dist(cmd.p, h.core.setpoint)))
    assert slowed, "the scenario must pass through the slowed band"
    assert all(0.0 < c.v_scale < 1.0 for c, _ in slowed)
    assert all(c.held == (lag > CFG.held_lag_m) for c, lag in slowed)
    assert 0 < sum(c.held for c, _ in slowed) < len(slowed), "both sides of held_lag_m must occur"
    assert not any(c.held for c in h.commands if c.mode is Mode.TRACKING)
    h.checker.check()


def test_reset_reseats_the_hand_and_accepts_the_new_sides_stream():
    """A side change: the node re-seats the hand at the new driver's pose; the agent's stream
    there is far from the old one, and must be followed at once (not held off as a jump)."""
    h = Harness(_core(start=(-0.5, 0.1, 0.0)))
    for _ in range(500):
        if h.k % 8 == 0:
            h.setpoint((-0.5, 0.2, 0.05))
        h.step()
    with pytest.raises(ValueError, match="p must be"):
        h.core.reset((0.0, math.nan, 0.0))
    assert h.core.setpoint == (-0.5, 0.2, 0.05)  # a refused reset changes nothing
    h.core.reset((0.5, 0.8, 0.0))
    assert h.core.setpoint is None and h.core.last_command.p == (0.5, 0.8, 0.0)
    cmd = h.core.step(h.now)
    assert cmd.mode is Mode.WATCHDOG_STOP and cmd.p == (0.5, 0.8, 0.0)
    h.k += 1
    h.checker = StreamChecker(cmd)  # a new arm pose: a new stream
    for i in range(600):
        if i % 8 == 0:
            assert h.setpoint((0.4, 0.7, 0.05))
        cmd = h.step()
        assert cmd.mode is Mode.TRACKING
    assert _dist(cmd.p, (0.4, 0.7, 0.05)) < 1e-9
    c = h.core.counters
    assert c["rejected_jump"] == 0 and c["rebases"] == 0 and c["watchdog_stops"] == 0
    h.checker.check()


# --------------------------------------------------------------------- never raise


@pytest.mark.parametrize("now", [math.nan, math.inf, -math.inf, None, "soon", 1e300])
def test_step_never_raises_and_brakes_on_a_broken_clock(now):
    h = Harness(_core())
    for _ in range(300):
        if h.k % 8 == 0:
            h.setpoint((0.6, 0.4, 0.1))
        h.step()
    assert _speed(h.commands[-1].v) > 0.5
    if now != 1e300:  # a finite time is a time; the rest is refused
        assert not h.core.offer_setpoint(now, (0.6, 0.4, 0.1)) and not h.core.offer_human(now, (0.0, 0.0, 0.0))
    for _ in range(300):
        cmd = h.core.step(now)
        h.checker.add(cmd)
        h.k += 1
        assert cmd.mode is Mode.WATCHDOG_STOP
    assert _speed(cmd.v) == 0.0
    h.checker.check()


def test_step_cost_measurement_runs():
    cost = measure_step_cost(n=400)
    assert cost["n"] == 400 and 0 < cost["median_us"] <= cost["p99_us"] <= cost["max_us"]
    assert sum(cost["periods_per_mode"].values()) == 400
