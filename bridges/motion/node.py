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
from array import array
import json
import math
import os
import sys
import threading
import time
from pathlib import Path
from typing import Any

from papac_net.config import load_toml
from papac_net.nodes.node import Node, setup_logging
from papac_net.task import load_task_config
from papac_net.task.view import TaskView
from papac_net.wire import contract as c
from papac_net.wire.session import add_zenoh_args

from bridges.motion.drivers.avatar import AvatarDriver

SPIN_S = 0.0003  # wake this long before a deadline and spin: sleep overshoots ~0.1 ms
STATE_PERIOD_S = 0.02


def add_args(p: argparse.ArgumentParser) -> None:
    add_zenoh_args(p)
    p.add_argument("--id", default="papac", help="the agent whose hand this bridge moves")
    p.add_argument("--actor", default="human", help="the human whose hand is tracked (separation)")
    p.add_argument("--driver", choices=("avatar", "sim-arm"), default="avatar")
    p.add_argument("--rate", type=float, default=None, help="control rate (Hz; default from config, 1000)")
    p.add_argument("--config", type=Path, default=None, help="motion TOML: [limits] [separation] [bridge]")
    p.add_argument("--layout", type=Path, default=None)
    p.add_argument("--actual-every", type=int, default=4, help="publish hand/<id>/actual every N periods")
    p.add_argument("--stats", type=Path, default=None, help="write timing and tracking figures here on exit")
    p.add_argument("--no-realtime", action="store_true", help="do not ask for SCHED_FIFO priority")
    p.add_argument("-v", "--verbose", action="store_true")


def make_driver(name: str, side: str, start: tuple[float, float, float], period: float):
    if name == "avatar":
        return AvatarDriver(start, period)
    from bridges.motion.drivers.sim_arm import SimArm
    return SimArm(side=side, period_s=period, start=start)


def _pct(vals, q: float) -> float:
    if not vals:
        return math.nan
    vals = sorted(vals)
    return vals[min(len(vals) - 1, int(q * len(vals)))]


def run(args: argparse.Namespace) -> int:
    from bridges.motion.bridge import BridgeCore
    from bridges.motion.config import MotionConfig

    setup_logging(args.verbose)
    cfg = load_toml(MotionConfig, args.config)
    if args.rate is not None:  # the monitor's loop period is the bridge's
        cfg = dataclasses.replace(cfg, bridge=dataclasses.replace(cfg.bridge, rate_hz=args.rate),
                                  separation=dataclasses.replace(cfg.separation, loop_period_s=1.0 / args.rate))
    bcfg = cfg.bridge
    rate = bcfg.rate_hz
    period = 1.0 / rate
    layout = load_task_config(args.layout).layout
    node = Node(args, "bridge", args.id)
    me, human, table = node.id, c.validate_id(args.actor, "actor"), args.table
    lock = threading.Lock()
    view = TaskView()

    side = "A"
    start = (*layout.side(side).rest_centre, 0.0)
    core = BridgeCore(cfg.limits, cfg.separation, bcfg, start)
    driver = make_driver(args.driver, side, start, period)
    driver.start()
    relocations = 0
    relocate_to: str | None = None

    def counters() -> dict[str, int]:
        return {**core.counters, "relocations": relocations}

    arrival = {"new": None}  # arrival time of an accepted setpoint no command has used yet

    def on_setpoint(key: str, msg: Any) -> None:
        now = time.monotonic()
        with lock:
            if relocate_to is not None:
                return  # braking to rest before the robot changes sides: no new targets
            if core.offer_setpoint(now, msg.p, msg.vel) and arrival["new"] is None:
                arrival["new"] = now

    def on_human(key: str, msg: Any) -> None:
        with lock:
            core.offer_human(time.monotonic(), msg.p, msg.vel or None)

    def on_state(key: str, msg: Any) -> None:
        with lock:
            view.apply(msg)

    node.subscribe(c.Kind.AGENT_SETPOINT, c.agent_setpoint_key(table, me), on_setpoint)
    node.subscribe(c.Kind.TRACKER_HAND, c.tracker_hand_key(table, human), on_human)
    node.subscribe(c.Kind.TASK_STATE, c.task_state_key(table), on_state)
    cmd_out = node.outbox(c.Kind.BRIDGE_COMMAND, c.bridge_command_key(table, me))
    act_out = node.outbox(c.Kind.HAND_ACTUAL, c.hand_actual_key(table, me))
    state_out = node.outbox(c.Kind.BRIDGE_STATE, c.bridge_state_key(table, me))

    periods = array("d")  # compact: 1 kHz for a whole session
    lateness = array("d")
    tracking = array("d")
    step_cost = array("d")
    sp_latency = array("d")  # setpoint arrival -> the command computed from it, published
    misses = 0
    n = 0
    next_state = 0.0
    gc.freeze()  # what exists now is never collected: shorter pauses in the loop
    sys.setswitchinterval(0.0002)  # hand the GIL over quickly between loop and callbacks
    if not args.no_realtime:
        try:
            # A 1 kHz loop on a shared machine misses deadlines when preempted; real-time
            # priority is what control loops on Linux use.  Needs root or CAP_SYS_NICE.
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(50))
        except (PermissionError, OSError, AttributeError) as e:
            node.log.warning("no real-time priority (%s): expect more missed deadlines", e)
    deadline = time.monotonic()
    last_start = None
    node.log.info("motion bridge for %s: driver %s at %.0f Hz", me, args.driver, rate)
    try:
        while not node.stopping.is_set():
            deadline += period
            sleep = deadline - time.monotonic() - SPIN_S
            if sleep > 0:
                time.sleep(sleep)
            while time.monotonic() < deadline:
                time.sleep(0)  # spin, but let Zenoh's callback threads have the GIL
            t0 = time.monotonic()
            late = t0 - deadline
            if late > period:
                misses += 1
                deadline = t0  # do not try to catch up a burst of periods
            lateness.append(late)
            if last_start is not None:
                periods.append(t0 - last_start)
            last_start = t0
            with lock:
                new_side = view.sides.get(me)
                if new_side is not None and new_side != side and relocate_to is None:
                    # A new block: the robot goes to the other side.  Setpoints are
                    # dropped, so the watchdog brings the hand to rest within its limits;
                    # then the driver is set up anew there and the command stream restarts
                    # from rest (v = a = 0 on both sides of the relocation).
                    relocate_to = new_side
                    node.log.info("side change to %s: stopping to relocate", new_side)
                cmd = core.step(t0)
                if (relocate_to is not None and cmd.mode == "watchdog_stop"
                        and max(abs(x) for x in (*cmd.v, *cmd.a)) < 1e-9):
                    side, relocate_to = relocate_to, None
                    start = (*layout.side(side).rest_centre, 0.0)
                    driver.stop()
                    driver = make_driver(args.driver, side, start, period)
                    driver.start()
                    core.reset(driver.actual())
                    relocations += 1
                    node.log.info("relocated to side %s", side)
                arrived, arrival["new"] = arrival["new"], None
            driver.command(cmd.p, cmd.v, cmd.a)
            actual = driver.actual()
            tracking.append(math.dist(cmd.p, actual))
            cmd_out.send(p=list(cmd.p), vel=list(cmd.v), acc=list(cmd.a))
            if arrived is not None:
                sp_latency.append(time.monotonic() - arrived)
            n += 1
            if n % args.actual_every == 0:
                act_out.send(p=list(actual), vel=list(cmd.v))
            if t0 >= next_state:
                next_state = t0 + STATE_PERIOD_S
                sep = cmd.separation_m if math.isfinite(cmd.separation_m) else 1000.0
                ko = driver.keep_out
                state_out.send(mode=str(cmd.mode), separation_m=min(sep, 1000.0),
                               s_p_m=min(cmd.s_p_m, 1000.0), v_scale=cmd.v_scale,
                               counters=counters(), held=cmd.held,
                               keep_out=None if ko is None else
                               {"centre": [ko.cx, ko.cy], "radius": ko.radius, "tail": [ko.ux, ko.uy]})
                node.publish_status(t0)
            step_cost.append(time.monotonic() - t0)
        return 0
    finally:
        driver.stop()
        if args.stats is not None:
            stats = {
                "periods": n, "rate_hz": rate, "missed_deadlines": misses,
                "missed_share": misses / n if n else math.nan,
                "period_p50_ms": _pct(periods, 0.5) * 1e3, "period_p99_ms": _pct(periods, 0.99) * 1e3,
                "period_max_ms": max(periods) * 1e3 if periods else math.nan,
                "jitter_p99_ms": _pct([abs(p - period) for p in periods], 0.99) * 1e3,
                "lateness_p99_ms": _pct(lateness, 0.99) * 1e3,
                "loop_work_p50_us": _pct(step_cost, 0.5) * 1e6, "loop_work_p99_us": _pct(step_cost, 0.99) * 1e6,
                "setpoint_to_command_p50_ms": _pct(sp_latency, 0.5) * 1e3,
                "setpoint_to_command_p99_ms": _pct(sp_latency, 0.99) * 1e3,
                "tracking_error_p99_m": _pct(tracking, 0.99), "tracking_error_max_m": max(tracking, default=math.nan),
                "counters": counters(), "min_separation_m": core.stats["min_separation_m"],
            }
            args.stats.write_text(json.dumps(stats))
        node.close()
