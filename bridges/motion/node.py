"""``papac motion-bridge``: the agent's setpoints, smoothed and guarded, to a driver.

Every control period (default 1 kHz) the bridge hands ruckig the latest accepted setpoint
of ``agent/<id>/setpoint`` (through :class:`~bridges.motion.bridge.BridgeCore`: input
guards, watchdog, speed and separation monitoring against ``tracker/<actor>/hand``),
sends the result to the driver and publishes:

- ``bridge/<id>/command`` every period: the commanded p, v, a (what an avatar or a viewer
  renders, and what the independent checker reads);
- ``hand/<id>/actual``: the driver's measured hand, every ``--actual-every`` periods;
- ``bridge/<id>/state`` at 50 Hz: mode, separation, S_p, v_scale, counters.

The loop sleeps until just before each deadline and spins the rest, because a plain
sleep overshoots by more than the jitter budget.  With ``--stats FILE`` it writes its
timing and tracking figures there when it stops.
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import json
import math
import os
import sys
import threading
import time
from array import array
from collections.abc import Callable
from typing import Any

from bridges.motion.bench import percentile
from bridges.motion.bridge import BridgeCore, Command, Mode
from bridges.motion.drivers.base import Driver, DriverError, JointDriver
from bridges.motion.vec import Vec3
from papac_net import plugins
from papac_net.argtypes import float_in, identifier, input_file, int_in, output_file
from papac_net.config import load_toml
from papac_net.nodes.node import Node, setup_logging
from papac_net.task import load_task_config
from papac_net.task.view import TaskView
from papac_net.wire import contract as c
from papac_net.wire.session import add_zenoh_args

#: Wake this long (s) before a deadline and spin the rest.  At the default priority a
#: sleep overshoots by ~0.1 ms and more; at SCHED_FIFO the kernel grants no timer slack
#: and wakes the thread within tens of us, so a short spin keeps the jitter and leaves
#: the other processes the core (0.3 ms of spin is 30% of a core at 1 kHz).
SPIN_S = {"default": 0.0003, "realtime": 0.00005}
STATE_PERIOD_S = 0.02
GAP_LOG_S = 0.05  # s: setpoints arriving further apart than this are logged
# A command this close to v = a = 0 is at rest: ruckig's stops end within rounding of zero.
REST_EPS = 1e-9


def add_args(p: argparse.ArgumentParser) -> None:
    add_zenoh_args(p)
    p.add_argument("--id", type=identifier, default="papac", help="the agent whose hand this bridge moves")
    p.add_argument("--actor", type=identifier, default="human", help="the human whose hand is tracked (separation)")
    p.add_argument(
        "--driver",
        choices=plugins.names("papac.drivers"),
        default="avatar",
        help="what the commands drive (installed driver plug-ins)",
    )
    p.add_argument(
        "--driver-option",
        type=_driver_option,
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="an option for the driver plug-in (e.g. a robot's address), repeatable",
    )
    p.add_argument(
        "--arm",
        type=identifier,
        default=None,
        help="which arm a simulated-arm driver simulates (sim-arm: ur5e, the default, or panda); "
        "the same as --driver-option arm=NAME",
    )
    p.add_argument(
        "--rate", type=float_in(10, 2000), default=None, help="control rate (Hz, 10..2000; default from config, 1000)"
    )
    p.add_argument("--config", type=input_file, default=None, help="motion TOML: [limits] [separation] [bridge]")
    p.add_argument("--layout", type=input_file, default=None, help="layout TOML (default: the shipped one)")
    p.add_argument("--actual-every", type=int_in(1, 1000), default=4, help="publish hand/<id>/actual every N periods")
    p.add_argument("--stats", type=output_file, default=None, help="write timing and tracking figures here on exit")
    p.add_argument("--no-realtime", action="store_true", help="do not ask for SCHED_FIFO priority")
    p.add_argument("-v", "--verbose", action="store_true", help="log at debug level")


def make_driver(name: str, side: str, start: tuple[float, float, float], period: float, options: dict[str, str]):
    """The driver plug-in ``name`` (entry point group ``papac.drivers``: a callable
    ``make(side, start, period_s, options) -> Driver``; docs/drivers.md)."""
    return plugins.load("papac.drivers", name)(side, start, period, options)


def _driver_option(text: str) -> tuple[str, str]:
    key, sep, value = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"must be KEY=VALUE, got {text!r}")
    return key, value


class Pacer:
    """Wakes the loop at each deadline of a fixed ``period`` (s); records how well it kept them.

    Sleeps until just before each deadline and spins the rest, because a plain sleep
    overshoots by more than the jitter budget.  A period missed by more than a whole
    period is counted and not caught up (no burst of periods after a stall).
    """

    def __init__(self, period: float, spin_s: float = SPIN_S["default"]) -> None:
        self.period, self.spin_s = period, spin_s
        self.deadline = time.monotonic()
        self.misses = 0
        self.periods = array("d")  # s between the starts of consecutive periods; compact: 1 kHz for a whole session
        self.lateness = array("d")  # s from each deadline to the period's start
        self._last_start: float | None = None

    def wait(self) -> float:
        """Block until the next deadline; return the period's start (monotonic s)."""
        self.deadline += self.period
        sleep = self.deadline - time.monotonic() - self.spin_s
        if sleep > 0:
            time.sleep(sleep)
        while time.monotonic() < self.deadline:
            time.sleep(0)  # spin, but let Zenoh's callback threads have the GIL
        t0 = time.monotonic()
        late = t0 - self.deadline
        if late > self.period:
            self.misses += 1
            self.deadline = t0  # do not try to catch up a burst of periods
        self.lateness.append(late)
        if self._last_start is not None:
            self.periods.append(t0 - self._last_start)
        self._last_start = t0
        return t0


class MotionLoop:
    """One motion bridge's period: step the core, command the driver, publish; and change sides.

    ``core`` guards and smooths; ``driver`` (started) moves the hand on ``side``;
    ``new_driver(side)`` builds a driver (not started) at that side's resting point, for
    a side change.  ``view`` is the task state the subscriber keeps; ``outboxes`` are the
    command, actual and state publishers (anything with ``send(**fields)``);
    ``publish_status(now)`` the node's health.  Zenoh's threads hand inputs over with
    :meth:`offer_setpoint` and :meth:`offer_human` (under :attr:`lock`); the node's loop
    calls :meth:`tick` once per period.
    """

    def __init__(
        self,
        me: str,
        core: BridgeCore,
        driver: Driver,
        side: str,
        new_driver: Callable[[str], Driver],
        view: TaskView,
        outboxes: tuple[Any, Any, Any],
        publish_status: Callable[[float], None],
        actual_every: int,
        log: Any,
    ) -> None:
        self.me, self.core, self.driver, self.side = me, core, driver, side
        self._new_driver = new_driver
        self.view = view
        self.cmd_out, self.act_out, self.state_out = outboxes
        self.publish_status = publish_status
        self.actual_every = actual_every
        self.log = log
        self.lock = threading.Lock()
        self.arrival: dict[str, float | None] = {
            "new": None
        }  # arrival (s) of an accepted setpoint no command has used yet
        self.relocate_to: str | None = None  # the side being relocated to, while braking to rest
        self.relocations = 0
        self.n = 0
        self.next_state = 0.0
        self.tracking = array("d")  # m, |command - actual| each period
        self.step_cost = array("d")  # s of loop work each period
        self.sp_latency = array("d")  # s, setpoint arrival -> the command computed from it, published
        self.sp_late_in_transit = 0  # gaps > 0.1 s at arrival whose sender stamps were <= 0.1 s apart
        self.sp_gaps = array("d")  # s between consecutive setpoint arrivals at the subscriber (accepted or not)
        self.last_actual: Vec3 | None = None  # the driver's measured tool point after the last period
        self.last_arrival = math.nan  # monotonic s of the last setpoint at the subscriber (accepted or not)
        self.newest_arrival = -math.inf  # monotonic s of the newest input stamped by a subscriber
        self._last_sent = math.nan  # the agent's stamp on the last setpoint (s)
        self._watchdog_seen = 0
        self._rejected_at_accept: dict[str, int] = {}  # the core's counters when it last accepted a setpoint

    @property
    def relocating(self) -> bool:
        """Whether a side change is pending (setpoints are dropped meanwhile)."""
        return self.relocate_to is not None

    def counters(self) -> dict[str, int]:
        """The core's counters plus ``relocations``."""
        return {**self.core.counters, "relocations": self.relocations}

    def begin_side_change(self, new_side: str | None) -> bool:
        """Start relocating when the task seats the agent on another side; True if this call started it.

        Setpoints are dropped from then on, so the watchdog brings the hand to rest
        within its limits before the driver is set up anew (:meth:`relocate_if_at_rest`).
        """
        if new_side is None or new_side == self.side or self.relocate_to is not None:
            return False
        self.relocate_to = new_side
        self.core.relocating = True
        return True

    def relocate_if_at_rest(self, cmd: Command) -> bool:
        """Finish a pending side change once ``cmd`` holds the hand at rest; True if it relocated.

        At rest means a watchdog stop with v = a = 0 (within ``REST_EPS``).  The old
        driver is stopped, a new one started on the new side, and the core re-seated at
        the new driver's measured hand: the command stream restarts from rest there
        (v = a = 0 on both sides of the relocation).
        """
        if (
            self.relocate_to is None
            or cmd.mode != Mode.WATCHDOG_STOP
            or max(abs(x) for x in (*cmd.v, *cmd.a)) >= REST_EPS
        ):
            return False
        self.side, self.relocate_to = self.relocate_to, None
        self.core.relocating = False  # reset() below re-arms onsets: waiting for a first setpoint is no event
        self.driver.stop()
        self.driver = self._new_driver(self.side)
        self.driver.start()
        joint = isinstance(self.driver, JointDriver) and self.core.joint_limits is not None
        self.core.reset(self.driver.actual(), arm=self.driver if joint else None)
        self.last_actual = None
        self.relocations += 1
        return True

    def tick(self, now: float) -> Command:
        """One control period starting at ``now`` (monotonic s); returns the command sent."""
        with self.lock:
            # The inputs' ages are judged at no earlier than their newest arrival stamp.
            # The period's start (``now``) precedes a stamp taken while the loop waited
            # for the lock or the GIL, and an arrival "from the future" reads as a clock
            # fault: a false watchdog stop, and a false protective stop for the hand.
            judged_at = max(now, self.newest_arrival)
            new_side = self.view.sides.get(self.me)
            if self.begin_side_change(new_side):
                self.log.info("side change to %s: stopping to relocate", new_side)
            cmd = self.core.step(judged_at, self.last_actual)
            if self.relocate_if_at_rest(cmd):
                self.log.info("relocated to side %s", self.side)
                # The new driver gets the re-seated core's command (its own pose, at rest),
                # not the old side's last one.
                cmd = self.core.last_command
            arrived, self.arrival["new"] = self.arrival["new"], None
            self._log_watchdog(judged_at)
        driver = self.driver
        joints = cmd.joints
        if joints is not None:
            driver.command_joints(*joints)  # type: ignore[attr-defined]  # a JointDriver: the core smooths its joints
        else:
            driver.command(cmd.p, cmd.v, cmd.a)
        actual = driver.actual()
        self.last_actual = actual
        self.tracking.append(math.dist(cmd.p, actual))
        if joints is None:
            self.cmd_out.send(p=list(cmd.p), vel=list(cmd.v), acc=list(cmd.a))
        else:
            names = self.driver.joint_names  # type: ignore[attr-defined]
            q, qd, qdd = joints
            self.cmd_out.send(
                p=list(cmd.p),
                vel=list(cmd.v),
                acc=list(cmd.a),
                joints={n: [q[i], qd[i], qdd[i]] for i, n in enumerate(names)},
            )
        if arrived is not None:
            self.sp_latency.append(time.monotonic() - arrived)
        self.n += 1
        if self.n % self.actual_every == 0:
            self.act_out.send(p=list(actual), vel=list(cmd.v))
        if now >= self.next_state:
            self.next_state = now + STATE_PERIOD_S
            self._publish_state(now, cmd)
        self.step_cost.append(time.monotonic() - now)
        return cmd

    def offer_setpoint(self, now: float, p: Any, vel: Any, sent: Any) -> None:
        """A setpoint that arrived at ``now`` (monotonic s), stamped ``sent`` by the agent (s)."""
        gap = sent_gap = math.nan
        with self.lock:
            if math.isfinite(self.last_arrival):
                gap = now - self.last_arrival
                self.sp_gaps.append(gap)
                sent_gap = sent - self._last_sent if isinstance(sent, float) else math.nan
                # Sent in time but arrived late: the delay is in transit or in this process.
                if gap > 0.1 and sent_gap <= 0.1:
                    self.sp_late_in_transit += 1
            self.last_arrival = now
            self.newest_arrival = max(self.newest_arrival, now)
            self._last_sent = sent if isinstance(sent, float) else math.nan
            if not self.relocating:  # (relocating: braking to rest before the side change, no new targets)
                if self.core.offer_setpoint(now, p, vel):
                    self._rejected_at_accept = self.core.counters
                    if self.arrival["new"] is None:
                        self.arrival["new"] = now
        if gap > GAP_LOG_S:  # half the watchdog's bound: what a stop would be made of, with whose delay it was
            self.log.warning("setpoint gap of %.0f ms at the bridge; sent %.0f ms apart", gap * 1e3, sent_gap * 1e3)

    def offer_human(self, now: float, p: Any, vel: Any) -> None:
        """A tracker sample of the human's hand that arrived at ``now`` (monotonic s)."""
        with self.lock:
            self.newest_arrival = max(self.newest_arrival, now)
            self.core.offer_human(now, p, vel)

    def _log_watchdog(self, now: float) -> None:
        """Say why, when the core counts a watchdog stop: a fault a cell logs with its cause."""
        stops = self.core.watchdog_stops
        if stops > self._watchdog_seen:
            counters = self.core.counters
            refused = {
                k: v - self._rejected_at_accept.get(k, 0) for k, v in counters.items() if k.startswith("rejected_")
            }
            self.log.warning(
                "watchdog stop: last setpoint arrived %.0f ms ago, the last accepted %.0f ms ago; refused since: %s",
                (now - self.last_arrival) * 1e3,
                (now - self.core.setpoint_arrival) * 1e3,
                ", ".join(f"{k} {v}" for k, v in refused.items() if v) or "none",
            )
        self._watchdog_seen = stops

    def _publish_state(self, now: float, cmd: Command) -> None:
        sep = cmd.separation_m if math.isfinite(cmd.separation_m) else 1000.0
        ko = self.driver.keep_out
        jl = self.core.joint_limits
        extra = {}
        if jl is not None:
            extra["joint_limits"] = {
                name: [
                    jl.max_velocity[i],
                    max(jl.max_acceleration[i], jl.brake_acceleration[i]),
                    max(jl.max_jerk[i], jl.brake_jerk[i]),
                ]
                for i, name in enumerate(self.driver.joint_names)  # type: ignore[attr-defined]
            }
        self.state_out.send(
            **extra,
            mode=str(cmd.mode),
            separation_m=min(sep, 1000.0),
            s_p_m=min(cmd.s_p_m, 1000.0),
            v_scale=cmd.v_scale,
            counters=self.counters(),
            held=cmd.held,
            keep_out=None if ko is None else {"centre": [ko.cx, ko.cy], "radius": ko.radius, "tail": [ko.ux, ko.uy]},
        )
        self.publish_status(now)

    def stats(self, pacer: Pacer, rate: float) -> dict[str, Any]:
        """Timing and tracking figures of the session (ms, us, m); percentiles by numpy."""
        n, period, periods, misses = self.n, 1.0 / rate, pacer.periods, pacer.misses
        # The subscriber may still append setpoint gaps: numpy must work on a copy, as an
        # array that exports its buffer (np.asarray) refuses to grow (BufferError there).
        with self.lock:
            gaps, late_in_transit = self.sp_gaps.tolist(), self.sp_late_in_transit
        return {
            "periods": n,
            "rate_hz": rate,
            "missed_deadlines": misses,
            "missed_share": misses / n if n else math.nan,
            "period_p50_ms": percentile(periods, 50) * 1e3,
            "period_p99_ms": percentile(periods, 99) * 1e3,
            "period_max_ms": max(periods) * 1e3 if periods else math.nan,
            "jitter_p99_ms": percentile([abs(p - period) for p in periods], 99) * 1e3,
            "lateness_p99_ms": percentile(pacer.lateness, 99) * 1e3,
            "loop_work_p50_us": percentile(self.step_cost, 50) * 1e6,
            "loop_work_p99_us": percentile(self.step_cost, 99) * 1e6,
            "setpoint_to_command_p50_ms": percentile(self.sp_latency, 50) * 1e3,
            "setpoint_to_command_p99_ms": percentile(self.sp_latency, 99) * 1e3,
            "setpoint_gap_p99_ms": percentile(gaps, 99) * 1e3,
            "setpoint_gap_max_ms": max(gaps, default=math.nan) * 1e3,
            "setpoint_gaps_over_100ms": sum(1 for g in gaps if g > 0.1),
            "setpoint_gaps_late_in_transit": late_in_transit,
            "tracking_error_p99_m": percentile(self.tracking, 99),
            "tracking_error_max_m": max(self.tracking, default=math.nan),
            "counters": self.counters(),
            "min_separation_m": self.core.stats["min_separation_m"],
        }


def run(args: argparse.Namespace) -> int:
    from bridges.motion.config import MotionConfig

    setup_logging(args.verbose)
    cfg = load_toml(MotionConfig, args.config)
    if args.rate is not None:  # the monitor's loop period is the bridge's
        cfg = dataclasses.replace(
            cfg,
            bridge=dataclasses.replace(cfg.bridge, rate_hz=args.rate),
            separation=dataclasses.replace(cfg.separation, loop_period_s=1.0 / args.rate),
        )
    rate = cfg.bridge.rate_hz
    period = 1.0 / rate
    options = dict(args.driver_option)
    if args.arm is not None:
        if options.get("arm", args.arm) != args.arm:
            raise SystemExit(f"error: --arm {args.arm} and --driver-option arm={options['arm']} disagree")
        options["arm"] = args.arm
    layout = load_task_config(args.layout).layout
    try:  # a driver that cannot start (bad option, arm unreachable) ends here, by name, before the network
        first_driver = make_driver(args.driver, "A", (*layout.side("A").rest_centre, 0.0), period, options)
        first_driver.start()
    except (ValueError, OSError, DriverError) as e:
        raise SystemExit(f"error: --driver {args.driver}: {e}") from None
    node = Node(args, "bridge", args.id)
    me, human, table = node.id, c.validate_id(args.actor, "actor"), args.table
    view = TaskView()

    def rest_start(side: str) -> Vec3:
        return (*layout.side(side).rest_centre, 0.0)

    def new_driver(side: str) -> Driver:
        return make_driver(args.driver, side, rest_start(side), period, options)

    side = "A"
    driver = first_driver
    # An arm with the joint-space capability gets commands it can follow: the core
    # smooths its joints (docs/drivers.md); any other driver gets Cartesian smoothing.
    arm = driver if isinstance(driver, JointDriver) else None
    core = BridgeCore(cfg.limits, cfg.separation, cfg.bridge, rest_start(side), arm=arm)
    outboxes = (
        node.outbox(c.Kind.BRIDGE_COMMAND, c.bridge_command_key(table, me)),
        node.outbox(c.Kind.HAND_ACTUAL, c.hand_actual_key(table, me)),
        node.outbox(c.Kind.BRIDGE_STATE, c.bridge_state_key(table, me)),
    )
    loop = MotionLoop(
        me, core, driver, side, new_driver, view, outboxes, node.publish_status, args.actual_every, node.log
    )

    # The subscribers only hand the decoded messages over, under the loop's lock.
    def on_setpoint(key: str, msg: Any) -> None:
        loop.offer_setpoint(time.monotonic(), msg.p, msg.vel, msg.t)

    def on_human(key: str, msg: Any) -> None:
        loop.offer_human(time.monotonic(), msg.p, msg.vel or None)

    def on_state(key: str, msg: Any) -> None:
        with loop.lock:
            view.apply(msg)

    node.subscribe(c.Kind.AGENT_SETPOINT, c.agent_setpoint_key(table, me), on_setpoint)
    node.subscribe(c.Kind.TRACKER_HAND, c.tracker_hand_key(table, human), on_human)
    node.subscribe(c.Kind.TASK_STATE, c.task_state_key(table), on_state, waits_for="the task's state")

    gc.freeze()  # what exists now is never collected: shorter pauses in the loop
    sys.setswitchinterval(0.0002)  # hand the GIL over quickly between loop and callbacks
    spin, scheduling = SPIN_S["default"], "default"
    if not args.no_realtime:
        try:
            # A 1 kHz loop on a shared machine misses deadlines when preempted; real-time
            # priority is what control loops on Linux use.  Needs root or CAP_SYS_NICE.
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(50))
            spin, scheduling = SPIN_S["realtime"], "fifo 50"
        except (PermissionError, OSError, AttributeError) as e:
            node.log.warning("no real-time priority (%s): expect more missed deadlines", e)
    pacer = Pacer(period, spin)
    node.log.info("motion bridge for %s: driver %s at %.0f Hz", me, args.driver, rate)
    try:
        while not node.stopping.is_set():
            loop.tick(pacer.wait())
        return 0
    finally:
        loop.driver.stop()
        if args.stats is not None:
            # Which driver: the demo's watch rebuilds it (not started) for the arm's bound.
            driver_info = {
                "driver": args.driver, "driver_options": options, "period_s": period, "scheduling": scheduling
            }  # fmt: skip
            args.stats.write_text(json.dumps({**loop.stats(pacer, rate), **driver_info}))
        node.close()
