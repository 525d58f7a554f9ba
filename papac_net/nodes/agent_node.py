"""``papac agent``: PAPAc as a Zenoh peer.

Inputs: ``task/state`` (the disc, its target, who holds it, where everyone stands),
``tracker/<actor>/hand`` (the co-actor's hand) and the co-actor tracker's liveliness
token (presence).  Output, every period (default 120 Hz): ``agent/<id>/setpoint`` from
the latest inputs, ``hand/<id>/actual`` while nothing else moves the hand, and
``agent/<id>/state`` at ~30 Hz.

- No tracker token: the co-actor is absent, PAPAc works alone (dynamic reach).
- A token but no sample for ``--stale`` seconds: the co-actor is present but its hand is
  unknown; the model is told so (it holds its pick decision and drops the obstacle),
  it is not fed the old position as if fresh.
- The model integrates with its fixed step (1 ms) to catch up with the wall clock each
  period, never more than 0.1 s at once (a stalled process resumes, not fast-forwards).
- ``--bridged``: a motion bridge moves the hand and publishes ``hand/<id>/actual``.  While
  the bridge holds the hand back (a protective or watchdog stop, the bridge's ``held``, the
  real hand lagging the model by more than 15 cm, or standing still with the model beyond
  the leash: :data:`STUCK_S`), the model re-anchors to the actual
  hand instead of integrating away from it, and a pass is released where the hand was
  held.  The re-anchoring moves the setpoint at most :data:`REANCHOR_SPEED_MPS`, so the
  bridge never sees it jump (a jump is refused, and refusals for 0.1 s are a watchdog
  stop); after a side change it waits until the bridge has moved the hand to the new side.
  Between holds, the model is kept on a leash of the actual hand (papac_net/model/leash.py),
  so it does not run ahead of an arm that cannot keep up; after a brake and go (the
  bridge's ``workspace_brakes`` counter moving on twice within ``follow.close_s``) the
  leash is ``follow.close_leash`` for ``follow.close_s``, so the arm sets off again close
  behind the model.
- ``--bridged``: the model's hand stays on the table (``HandAgent.table``), where the
  bridge's workspace is: a setpoint off it is refused, and refusals for 0.1 s are a
  watchdog stop.
- ``--bridged`` and the bridge's state fresh: the model avoids the co-actor's moving hand
  and keeps the separation above the bridge's S_p itself (``Perception.avoid``,
  papac_net/model/avoid.py and margin.py), so the bridge's slowed band and stops are a
  backstop.
- ``--trigger sample`` also computes and publishes as soon as a tracker sample arrives
  (lowest latency; the benchmark uses it).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import socket
import sys
import threading
import time
from typing import Any

from papac_net.argtypes import float_in, identifier, input_file, output_dir, port
from papac_net.config import load_toml
from papac_net.model import Goal, HandAgent, ModelParams, Perception, Seat
from papac_net.model.keepout import KeepOut
from papac_net.model.leash import leash_cap
from papac_net.nodes.node import Node, setup_logging
from papac_net.sim import fill_perception
from papac_net.task import load_task_config
from papac_net.task.view import TaskView
from papac_net.wire import contract as c
from papac_net.wire.session import add_zenoh_args

GOAL_NAMES = {Goal.REST: "rest", Goal.PICKUP: "pickup", Goal.TARGET: "target", Goal.PASS: "pass"}
MAX_CATCH_UP_S = 0.1
# The model this far from the real hand: the bridge (or the arm) is holding it back.  A
# moving hand lags its setpoint by v x latency (~5 cm at 1.5 m/s), so the threshold sits
# above that; while lifting off a released disc it is tight, so the real hand is clear of
# the disc before the model lowers it.
REANCHOR_LAG_M = 0.15
REANCHOR_LAG_RELEASING_M = 0.04
# Beyond the leash the model goes no faster than the real hand: if that hand stands still
# (its setpoint out of the arm's reach, say next to the arm's own base), so does the model,
# and neither moves again.  A real hand this slow for this long with the model beyond the
# leash is not following it: the model is re-anchored to it, as if held, until it is back
# within DRAWN_M of it.
STUCK_SPEED_MPS = 0.02
STUCK_S = 0.2
DRAWN_M = 0.005
ACTUAL_STALE_S = 0.1
STOP_MODES = ("protective_stop", "watchdog_stop")
# The bridge publishes its state at 50 Hz: older than this, the model stops using S_p.
BRIDGE_STALE_S = 0.1
# The bridge refuses a setpoint farther from the last one than its velocity limit (2 m/s
# per axis) times the time between them plus 2 cm; the model itself moves up to 2.6 m/s.
# Re-anchoring adds at most this speed, which keeps a 120 Hz stream within that bound.
REANCHOR_SPEED_MPS = 1.2
# After a side change the bridge has relocated once its ``relocations`` counter moves on,
# or (a bridge that does not count them) once the actual hand is this close to the new
# side's resting centre, where the bridge re-seats it.
RELOCATED_M = 0.05
STATE_PERIOD_S = 1 / 30


def add_args(p: argparse.ArgumentParser) -> None:
    add_zenoh_args(p)
    p.add_argument("--id", type=identifier, default="papac", help="this agent's id (its actor name in the task)")
    p.add_argument("--actor", type=identifier, default="human", help="the co-actor's tracker id")
    p.add_argument("--rate", type=float_in(1, 1000), default=120.0, help="setpoint rate (Hz), 1..1000")
    p.add_argument(
        "--trigger",
        choices=("rate", "sample"),
        default="rate",
        help="also publish on every co-actor sample (sample) or only at the rate",
    )
    p.add_argument(
        "--stale",
        type=float_in(0, 60, lo_open=True),
        default=0.25,
        help="co-actor sample older than this is unknown (s)",
    )
    p.add_argument("--params", type=input_file, default=None, help="model parameters TOML (default: built in)")
    p.add_argument("--layout", type=input_file, default=None, help="layout TOML (default: the shipped one)")
    p.add_argument("--seed", type=int, default=0, help="seed of PAPAc's noise and resting spots")
    p.add_argument(
        "--bridged",
        action="store_true",
        help="a motion bridge moves the hand: follow its hand/<id>/actual and bridge/<id>/state",
    )
    p.add_argument("--log-dir", type=output_dir, default=None, help="append sub-movements here (JSON lines)")
    p.add_argument("--udp-echo", type=port, default=None, help="echo UDP on 127.0.0.1:PORT (latency floor)")
    p.add_argument("-v", "--verbose", action="store_true", help="log at debug level")


def udp_echo(port: int, stop: threading.Event) -> None:
    """Echo datagrams back: the floor the latency benchmark compares Zenoh with."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", port))
        s.settimeout(0.2)
        while not stop.is_set():
            try:
                data, addr = s.recvfrom(2048)
            except TimeoutError:
                continue
            s.sendto(data, addr)


class Inputs:
    """The latest accepted inputs, written by Zenoh's threads, read by the loop."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.view = TaskView()
        self.co: tuple[float, float, float, float] | None = None
        self.co_arrival = -1e9
        self.co_seq = -1
        self.co_prev: tuple[float, float, float] | None = None  # t (sender), x, y
        self.present = False
        self.on_sample: Any = None  # --trigger sample: tick straight from the callback
        self.actual: tuple[float, float, float, float] | None = None  # x, y, z, speed (bridged)
        self.actual_arrival = -1e9
        self.bridge_mode = "tracking"
        self.bridge_held = False
        self.keep_out: KeepOut | None = None  # the arm's, from bridge/<id>/state
        self.bridge_arrival = -1e9
        self.s_p = math.nan  # m, the bridge's protective separation distance (nan: it has none)
        self.relocations = 0  # the bridge's count of side changes done
        self.wall_brakes = 0  # the bridge's count of workspace-guard brakes


def keep_out_from_wire(ko: Any) -> KeepOut | None:
    """The zone in a decoded ``bridge/<id>/state`` ``keep_out`` field (None: no zone,
    the field absent).

    ValueError for one the contract lets through but that is no zone (a tail that is not
    a unit vector): the caller rejects the payload.
    """
    if not ko:  # UNSET: a driver with no body
        return None
    (cx, cy), (ux, uy) = ko.centre, ko.tail
    return KeepOut(cx, cy, ko.radius, ux, uy)


class AgentLoop:
    """One agent's period: perceive the latest inputs, integrate the model up to now, publish.

    The node's loop calls :meth:`tick` at the rate; with ``--trigger sample`` the tracker
    callback calls it too (no thread hop), hence :attr:`lock`.
    """

    def __init__(
        self,
        me: str,
        agent: HandAgent,
        inp: Inputs,
        layout: Any,
        node: Node,
        stale_s: float,
        setpoint: Any,
        state: Any,
        actual: Any | None,
        bridged: bool = False,
    ) -> None:
        self.me, self.agent, self.inp, self.layout = me, agent, inp, layout
        self.log, self.inbox, self.stale_s = node.log, node.inbox, stale_s
        self.setpoint, self.state, self.actual = setpoint, state, actual  # outboxes; actual None when bridged
        self.per = Perception()
        self.side: str | None = None  # where the task last seated us
        self.trial = -1  # the trial new_trial() was last called for
        self.model_t = time.monotonic()  # the wall-clock time the model has been integrated to
        self.next_state = 0.0
        self.lock = threading.Lock()
        self.bridged = bridged
        if bridged:  # the bridge refuses setpoints off its workspace: keep the hand on the table
            agent.table = layout.bounds
        self.relocating = False  # a side change: the bridge is moving the hand to the new side
        self.relocations_seen = 0  # the bridge's relocations counter at the side change
        self.last_tick = self.model_t
        self.stuck_s = 0.0  # how long the real hand has stood still with the model beyond the leash
        self.drawing = False  # re-anchoring the model to a real hand that stood still (STUCK_S)
        self.close_until = -math.inf  # the close leash holds until then (monotonic s)
        self.wall_brakes_seen = 0  # the bridge's workspace_brakes counter when last read
        self.last_wall_brake = -math.inf  # when it last moved on (monotonic s)

    def tick(self, now: float, periodic: bool = True) -> None:
        """Perceive, integrate up to ``now`` (monotonic s), publish the setpoint.

        ``periodic`` (the rate's tick, not a sample's): also the hand's actual position and,
        every :data:`STATE_PERIOD_S`, the state; a tick from a tracker sample publishes
        only the setpoint, the one output its latency is measured on.
        """
        agent, inp, per = self.agent, self.inp, self.per
        with inp.lock:
            v = inp.view
            my_side = v.sides.get(self.me)
            new_trial = v.trial != self.trial and v.phase in ("free", "held")
            fresh = inp.present and now - inp.co_arrival <= self.stale_s
            fill_perception(per, self.me, v, inp.co if fresh else None, present=inp.present)
            src_seq = inp.co_seq if fresh else -1
            anchor = v.hands.get(self.me)
            trial_now = v.trial
            real = inp.actual if now - inp.actual_arrival <= ACTUAL_STALE_S else None
            stopped = inp.bridge_mode in STOP_MODES or inp.bridge_held
            per.keep_out = inp.keep_out
            per.avoid = self.bridged and now - inp.bridge_arrival <= BRIDGE_STALE_S
            per.s_p = inp.s_p
            relocations = inp.relocations
            wall_brakes = inp.wall_brakes
        if my_side is not None and my_side != self.side:
            sl = self.layout.side(my_side)
            first = self.side is None
            agent.seat(Seat(my_side, sl.rest_centre, sl.rest_size), place_at_rest=True)
            if first and anchor is not None:
                agent.reanchor(*anchor)  # a restart: pick up where the task last saw us
            # The bridge brakes the hand on the old side, then re-seats it at this side's
            # resting centre: until then the actual hand is not ours to follow.
            self.relocating = not first and self.bridged
            self.relocations_seen = relocations
            self.side = my_side
            self.log.info("standing on side %s", my_side)
        if new_trial:
            self.trial = trial_now
            agent.new_trial()
        if real is not None and self.relocating:
            rc = agent.seat_.rest_centre if agent.seat_ is not None else (real[0], real[1])
            self.relocating = (
                relocations == self.relocations_seen and math.hypot(real[0] - rc[0], real[1] - rc[1]) > RELOCATED_M
            )
            if self.relocating:
                real = None
        if real is not None:
            lag = ((agent.x - real[0]) ** 2 + (agent.y - real[1]) ** 2) ** 0.5
            fp = agent.params.follow
            if wall_brakes > self.wall_brakes_seen:
                # Braked again within close_s of the last brake: brake and go.  Setting off
                # from rest, a model that lunges ahead asks the arm's joints for targets they
                # reach only late, and the arm brakes again (docs/model.md).
                if now - self.last_wall_brake < fp.close_s:
                    self.close_until = now + fp.close_s
                self.last_wall_brake = now
            self.wall_brakes_seen = wall_brakes
            leash = min(fp.leash, fp.close_leash) if fp.close_leash and now < self.close_until else fp.leash
            beyond = self.bridged and leash and lag > leash and real[3] < STUCK_SPEED_MPS
            self.stuck_s = self.stuck_s + max(now - self.last_tick, 0.0) if beyond else 0.0
            self.drawing = self.stuck_s >= STUCK_S or (self.drawing and lag > DRAWN_M)
            per.held = (
                stopped or lag > (REANCHOR_LAG_RELEASING_M if agent.releasing else REANCHOR_LAG_M) or self.drawing
            )
            if per.held:
                # Toward the real hand, no faster than the bridge accepts a setpoint to move.
                step = REANCHOR_SPEED_MPS * max(now - self.last_tick, 0.0)
                f = 1.0 if lag <= step else step / lag
                agent.reanchor(agent.x + f * (real[0] - agent.x), agent.y + f * (real[1] - agent.y), speed=real[3])
            per.speed_cap = leash_cap(lag, real[3], leash, fp.leash_time) if self.bridged and leash else math.inf
        else:
            per.held = False
            per.speed_cap = math.inf
        self.last_tick = now
        cap = int(MAX_CATCH_UP_S / agent.dt)
        if self.side is not None:
            steps = min(int((now - self.model_t) / agent.dt), cap)
            for _ in range(steps):
                agent.step(per)
            self.model_t = now if steps == cap else self.model_t + steps * agent.dt
        else:
            self.model_t = now  # not seated yet: nothing to integrate
        pos, vel = agent.position, agent.velocity
        self.setpoint.send(p=pos, vel=vel, src_seq=src_seq)
        if not periodic:
            return
        if self.actual is not None:
            self.actual.send(p=pos, vel=vel)
        if now >= self.next_state:
            self.next_state = now + STATE_PERIOD_S
            self.state.send(
                goal=GOAL_NAMES[agent.goal],
                x_s=agent.x_s,
                x_p=agent.x_p,
                alpha_s=agent.alpha_s,
                alpha_p=agent.alpha_p,
                coactor_present=per.coactor_present,
                coactor_fresh=fresh,
                rejected=self.inbox.rejected_counts(),
            )

    def safe_tick(self, periodic: bool = True) -> None:
        """:meth:`tick` now, logging (never raising) whatever goes wrong in one period."""
        with self.lock:
            try:
                self.tick(time.monotonic(), periodic)
            except Exception:  # a control loop never dies of one bad period: log, go on
                self.log.exception("agent tick failed")


def run(args: argparse.Namespace) -> int:
    setup_logging(args.verbose)
    params = load_toml(ModelParams, args.params)
    layout = load_task_config(args.layout).layout
    node = Node(args, "agent", args.id)
    me, co_id, table = node.id, c.validate_id(args.actor, "actor"), args.table
    agent = HandAgent(params.agent, dt=params.dt, seed=args.seed, record_submovements=args.log_dir is not None)
    inp = Inputs()
    trigger_on_sample = args.trigger == "sample"

    def on_state(key: str, msg: Any) -> None:
        # The wire bounds the index loosely; the layout this agent loaded is the truth.
        if msg.target is not None and not 0 <= msg.target.index < layout.n_targets:
            node.inbox.reject(
                c.Kind.TASK_STATE,
                key,
                f"target.index = {msg.target.index} outside this layout's 0..{layout.n_targets - 1}",
                reason="layout",
            )
            return
        with inp.lock:
            inp.view.apply(msg)

    def on_hand(key: str, msg: Any) -> None:
        p, t, vel = msg.p, msg.t, msg.vel
        with inp.lock:
            if vel:
                vx, vy = vel[0], vel[1]
            elif inp.co_prev is not None and t > inp.co_prev[0]:
                dt = t - inp.co_prev[0]
                vx, vy = (p[0] - inp.co_prev[1]) / dt, (p[1] - inp.co_prev[2]) / dt
            else:
                vx = vy = 0.0
            inp.co_prev = (t, p[0], p[1])
            inp.co = (p[0], p[1], vx, vy)
            inp.co_arrival = time.monotonic()
            inp.co_seq = msg.seq
        if inp.on_sample is not None:
            inp.on_sample()

    def on_alive(key: str, alive: bool) -> None:
        with inp.lock:
            inp.present = alive
        node.log.info("co-actor %s %s", co_id, "present" if alive else "gone: working alone")

    node.subscribe(c.Kind.TASK_STATE, c.task_state_key(table), on_state, waits_for="the task's state")
    node.subscribe(c.Kind.TRACKER_HAND, c.tracker_hand_key(table, co_id), on_hand)
    node.watch_liveliness(c.alive_key(table, "tracker", co_id), on_alive)
    if args.bridged:

        def on_actual(key: str, msg: Any) -> None:
            p, vel = msg.p, msg.vel
            speed = (vel[0] ** 2 + vel[1] ** 2) ** 0.5 if vel else 0.0
            with inp.lock:
                inp.actual = (p[0], p[1], p[2], speed)
                inp.actual_arrival = time.monotonic()

        def on_bridge(key: str, msg: Any) -> None:
            try:
                keep_out = keep_out_from_wire(msg.keep_out)
            except ValueError as e:  # well-formed on the wire but not a zone (e.g. a zero tail)
                node.inbox.reject(c.Kind.BRIDGE_STATE, key, str(e))
                return
            with inp.lock:
                inp.bridge_mode = msg.mode
                inp.bridge_held = msg.held is True
                inp.keep_out = keep_out
                # 1000 m is the contract's ceiling: the bridge has no human sample, no S_p.
                inp.s_p = msg.s_p_m if msg.s_p_m < 1000.0 else math.nan
                inp.bridge_arrival = time.monotonic()
                inp.relocations = msg.counters.get("relocations", inp.relocations)
                inp.wall_brakes = msg.counters.get("workspace_brakes", inp.wall_brakes)

        node.subscribe(c.Kind.HAND_ACTUAL, c.hand_actual_key(table, me), on_actual)
        node.subscribe(c.Kind.BRIDGE_STATE, c.bridge_state_key(table, me), on_bridge)
    # Express: a setpoint is sent at once, never held back to fill a batch.
    setpoint = node.outbox(c.Kind.AGENT_SETPOINT, c.agent_setpoint_key(table, me), express=True)
    state = node.outbox(c.Kind.AGENT_STATE, c.agent_state_key(table, me))
    actual = None if args.bridged else node.outbox(c.Kind.HAND_ACTUAL, c.hand_actual_key(table, me))
    if args.udp_echo is not None:
        threading.Thread(target=udp_echo, args=(args.udp_echo, node.stopping), daemon=True).start()
    sublog = None
    if args.log_dir is not None:
        args.log_dir.mkdir(parents=True, exist_ok=True)
        sublog = (args.log_dir / f"submovements-{me}.jsonl").open("a", encoding="utf-8")

    loop = AgentLoop(me, agent, inp, layout, node, args.stale, setpoint, state, actual, bridged=args.bridged)
    period = 1.0 / args.rate
    if trigger_on_sample:
        inp.on_sample = lambda: loop.safe_tick(periodic=False)
    # Zenoh's callback thread must win the GIL from the loop thread at once, not after
    # Python's default 5 ms switch interval.
    sys.setswitchinterval(0.0002)
    node.raise_loop_priority()  # the setpoints' clock runs ahead of the callbacks
    next_tick = time.monotonic()
    try:
        while not node.stopping.is_set():
            node.sleep_until(next_tick)
            loop.safe_tick()
            now = time.monotonic()
            node.publish_status(now)
            if sublog is not None and agent.submovements:
                with loop.lock:
                    done, agent.submovements[:] = list(agent.submovements), []
                for sm in done:
                    sublog.write(json.dumps(dataclasses.asdict(sm)) + "\n")
                sublog.flush()
            next_tick += period
            if next_tick < now:
                next_tick = now + period  # overran: skip, do not burst
        return 0  # stopped by SIGINT/SIGTERM: a clean stop
    finally:
        if sublog is not None:
            agent.finish()
            for sm in agent.submovements:
                sublog.write(json.dumps(dataclasses.asdict(sm)) + "\n")
            sublog.close()
        node.close()
