"""The motion node's period (MotionLoop): commands, publishing and the side change, with fake I/O."""

import math
import threading
from types import SimpleNamespace

import pytest

from bridges.motion.bridge import BridgeConfig, BridgeCore, Command, Mode
from bridges.motion.limits import MotionLimits
from bridges.motion.node import MotionLoop, Pacer
from bridges.motion.separation import SeparationConfig

REST = {"A": (0.3, 0.15, 0.0), "B": (0.3, 0.686, 0.0)}
T0 = 1000.0
Z = (0.0, 0.0, 0.0)


class FakeDriver:
    """Follows its command exactly, and records its life."""

    def __init__(self, side: str) -> None:
        self.side, self.p, self.keep_out = side, REST[side], None
        self.started = self.stopped = False
        self.commands: list[tuple] = []

    def start(self) -> None:
        self.started = True

    def stop(self) -> None:
        self.stopped = True

    def command(self, p, v, a) -> None:
        assert self.started and not self.stopped, "commanded while not running"
        self.commands.append(tuple(p))
        self.p = tuple(p)

    def actual(self):
        return self.p


class Outbox:
    def __init__(self) -> None:
        self.sent: list[dict] = []

    def send(self, **fields) -> None:
        self.sent.append(fields)


class Log:
    def info(self, *a) -> None:
        pass


def _loop(cfg: BridgeConfig | None = None) -> tuple[MotionLoop, list[FakeDriver]]:
    cfg = cfg or BridgeConfig(require_human=False)
    core = BridgeCore(MotionLimits(), SeparationConfig(loop_period_s=cfg.dt), cfg, REST["A"])
    made: list[FakeDriver] = []

    def new_driver(side: str) -> FakeDriver:
        made.append(FakeDriver(side))
        return made[-1]

    first = new_driver("A")
    first.start()
    view = SimpleNamespace(sides={})
    loop = MotionLoop(
        "papac", core, first, "A", new_driver, view, (Outbox(), Outbox(), Outbox()), lambda now: None, 4, Log()
    )
    return loop, made


def _cmd(mode: Mode, v=Z, a=Z) -> Command:
    return Command((0.3, 0.3, 0.1), v, a, mode, 0.0, math.inf, math.inf, True, "test")


def test_relocation_waits_for_a_pending_side_change_and_for_rest():
    loop, made = _loop()
    at_rest = _cmd(Mode.WATCHDOG_STOP)
    assert not loop.relocate_if_at_rest(at_rest), "relocated with no side change pending"
    assert not loop.begin_side_change(None) and not loop.begin_side_change("A"), "no change: same side"
    assert loop.begin_side_change("B") and loop.relocating
    assert not loop.begin_side_change("B"), "a pending change is not started twice"
    for cmd in (
        _cmd(Mode.WATCHDOG_STOP, v=(0.0, 1e-6, 0.0)),  # still moving
        _cmd(Mode.WATCHDOG_STOP, a=(0.0, 0.0, -1e-6)),  # still decelerating
        _cmd(Mode.PROTECTIVE_STOP),
        _cmd(Mode.TRACKING),
    ):  # not the watchdog's rest
        assert not loop.relocate_if_at_rest(cmd), cmd
    assert loop.driver is made[0] and loop.side == "A" and loop.relocations == 0
    assert loop.relocate_if_at_rest(at_rest)
    old, new = made
    assert old.stopped and new.side == "B" and new.started and not new.stopped
    assert loop.driver is new and loop.side == "B" and not loop.relocating and loop.relocations == 1
    assert loop.counters()["relocations"] == 1
    # The core is re-seated at the new driver's hand, at rest, waiting for a setpoint.
    last = loop.core.last_command
    assert last.p == REST["B"] and last.v == Z and last.mode is Mode.WATCHDOG_STOP
    assert loop.core.setpoint is None
    assert not loop.relocate_if_at_rest(at_rest), "relocated twice"


def test_a_side_change_in_the_task_brakes_then_relocates_within_ticks():
    loop, made = _loop()
    now = T0
    # Track a setpoint away from the start so that the hand is moving when the side changes.
    for k in range(300):
        with loop.lock:
            loop.core.offer_setpoint(now, (0.3 + 0.001 * k, 0.15, 0.05), (1.0, 0.0, 0.0))
        cmd = loop.tick(now)
        now += loop.core.dt
    assert cmd.mode is Mode.TRACKING and max(abs(x) for x in cmd.v) > 0.1
    loop.view.sides["papac"] = "B"
    ticks = 0
    while loop.relocations == 0:
        cmd = loop.tick(now)
        now += loop.core.dt
        ticks += 1
        assert loop.relocating or loop.relocations == 1
        assert ticks < 1000, "never relocated"
    # The watchdog first had to notice the missing setpoints, then brake to rest.
    assert ticks > int(loop.core.config.setpoint_timeout_s / loop.core.dt)
    assert made[0].stopped and loop.driver is made[1] and loop.side == "B"
    cmd = loop.tick(now)
    assert cmd.p == pytest.approx(REST["B"]) and cmd.v == Z
    assert made[1].commands[-1] == pytest.approx(REST["B"])
    assert loop.tick(now + loop.core.dt) and loop.relocations == 1, "relocated again on the same side"
    # The brake for the relocation is no watchdog fault, nor is waiting for the new side's first setpoint.
    for _ in range(300):
        loop.tick(now)
        now += loop.core.dt
    assert loop.counters()["watchdog_stops"] == 0, loop.counters()


def test_tick_publishes_command_actual_and_state():
    loop, _ = _loop()
    cmd_out, act_out, state_out = loop.cmd_out, loop.act_out, loop.state_out
    now = T0
    for _ in range(8):
        loop.tick(now)
        now += loop.core.dt
    assert len(cmd_out.sent) == 8 and len(act_out.sent) == 2  # actual every 4th period
    assert len(state_out.sent) == 1  # 50 Hz: once in 8 ms
    assert state_out.sent[0]["counters"]["relocations"] == 0
    assert len(loop.tracking) == len(loop.step_cost) == 8


class RecordingLog(Log):
    def __init__(self) -> None:
        self.warnings: list[str] = []

    def warning(self, fmt: str, *args) -> None:
        self.warnings.append(fmt % args)


def test_inputs_stamped_after_the_period_began_are_fresh_not_a_clock_fault():
    # A period starts at ``now``; while the loop waits for the lock (or the GIL), a
    # setpoint and a hand sample arrive, stamped later than ``now`` by more than the
    # core's clock slack.  They are the freshest inputs there are: no stop of any kind.
    cfg = BridgeConfig(require_human=True)
    loop, _ = _loop(cfg)
    loop.log = RecordingLog()
    now = T0
    for k in range(600):  # past the separation monitor's resume hold
        loop.offer_human(now, (0.3, 0.6, 0.05), (0.0, 0.0, 0.0))
        loop.offer_setpoint(now, (0.3 + 0.0002 * k, 0.15, 0.05), (0.2, 0.0, 0.0), now)
        cmd = loop.tick(now)
        now += cfg.dt
    assert cmd.mode is Mode.TRACKING, cmd
    late = 0.02  # > CLOCK_SLACK_S
    for k in range(600, 800):
        loop.offer_human(now + late, (0.3, 0.6, 0.05), (0.0, 0.0, 0.0))
        loop.offer_setpoint(now + late, (0.3 + 0.0002 * k, 0.15, 0.05), (0.2, 0.0, 0.0), now + late)
        cmd = loop.tick(now)
        assert cmd.mode is Mode.TRACKING, (k, cmd)
        now += cfg.dt
    c = loop.counters()
    assert c["watchdog_stops"] == 0 and c["protective_stops"] == 0, c
    assert loop.log.warnings == []


def test_inputs_stamped_out_of_order_are_judged_at_the_newest_stamp():
    # Two subscriber threads stamp their samples, then queue for the lock: a hand sample
    # stamped before a setpoint can take the lock after it.  The period is judged at the
    # newest stamp seen, not the last one handed over, so the setpoint is never "from the
    # future" (a false watchdog stop: it read as arrived -5 ms ago).
    cfg = BridgeConfig(require_human=True)
    loop, _ = _loop(cfg)
    loop.log = RecordingLog()
    now = T0
    for k in range(800):
        sp, hand = (0.3 + 0.0002 * k, 0.15, 0.05), (0.3, 0.6, 0.05)
        if k < 600:  # past the separation monitor's resume hold, in order
            loop.offer_human(now, hand, (0.0, 0.0, 0.0))
            loop.offer_setpoint(now, sp, (0.2, 0.0, 0.0), now)
        else:  # the setpoint stamped 7 ms after the hand sample, handed over first
            loop.offer_setpoint(now + 0.008, sp, (0.2, 0.0, 0.0), now + 0.008)
            loop.offer_human(now + 0.001, hand, (0.0, 0.0, 0.0))
        cmd = loop.tick(now)
        if k >= 600:
            assert cmd.mode is Mode.TRACKING, (k, cmd)
        now += cfg.dt
    c = loop.counters()
    assert c["watchdog_stops"] == 0 and c["protective_stops"] == 0, c
    assert loop.log.warnings == []


def test_a_watchdog_stop_is_logged_with_its_cause():
    loop, _ = _loop()
    loop.log = RecordingLog()
    now = T0
    for k in range(100):
        loop.offer_setpoint(now, (0.3 + 0.0005 * k, 0.15, 0.05), (0.5, 0.0, 0.0), now)
        loop.tick(now)
        now += loop.core.dt
    # Then only setpoints the core refuses (outside the workspace): the watchdog stops the hand.
    for _ in range(200):
        loop.offer_setpoint(now, (50.0, 0.15, 0.05), (0.0, 0.0, 0.0), now)
        loop.tick(now)
        now += loop.core.dt
    assert loop.counters()["watchdog_stops"] == 1, loop.counters()
    assert len(loop.log.warnings) == 1, loop.log.warnings
    # One arrived in the period that stopped; refused since the last accepted one: every
    # one from the first out-of-workspace setpoint to the stop (0.1 s at 1 kHz).
    assert "last setpoint arrived 0 ms ago, the last accepted 101 ms ago" in loop.log.warnings[0], loop.log.warnings
    assert "rejected_workspace 101" in loop.log.warnings[0], loop.log.warnings


def test_a_setpoint_gap_near_the_watchdogs_bound_is_logged_with_the_senders_gap():
    loop, _ = _loop()
    loop.log = RecordingLog()
    p, v = (0.3, 0.15, 0.05), (0.0, 0.0, 0.0)
    loop.offer_setpoint(T0, p, v, 100.0)
    loop.offer_setpoint(T0 + 0.03, p, v, 100.03)  # within bounds: nothing said
    loop.offer_setpoint(T0 + 0.09, p, v, 100.04)  # sent 10 ms after the last, arrived 60 ms after
    assert loop.log.warnings == ["setpoint gap of 60 ms at the bridge; sent 10 ms apart"], loop.log.warnings


def test_the_stats_at_exit_do_not_break_a_subscriber_still_delivering():
    # At exit the node computes its figures while a Zenoh thread may still hand over a
    # setpoint: numpy holding the gaps' buffer made that append raise (a traceback in the
    # bridge's log).  A feeder thread appends throughout twenty computations.
    loop, _ = _loop()
    loop.log = RecordingLog()
    loop.sp_gaps.extend([0.008] * 300_000)  # a long session's worth: numpy takes its time
    errors: list[BaseException] = []
    stop = threading.Event()

    def feed() -> None:
        t = T0
        while not stop.is_set():
            try:
                loop.offer_setpoint(t, (0.3, 0.15, 0.05), Z, t)
            except BaseException as e:  # noqa: BLE001 - the test reports whatever it was
                errors.append(e)
                return
            t += 0.008

    feeder = threading.Thread(target=feed)
    feeder.start()
    try:
        for _ in range(20):
            figures = loop.stats(Pacer(0.001), 1000.0)
    finally:
        stop.set()
        feeder.join()
    assert errors == [], errors
    assert figures["setpoint_gap_max_ms"] >= 8.0
