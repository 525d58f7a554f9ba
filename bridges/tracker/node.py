"""``papac tracker-bridge``: publish a tracker source's hand samples on the network.

``--source sim`` runs the simulated human (closing the loop through the network: it
perceives ``task/state`` and the agent's ``hand/<id>/actual``), ``replay`` a recorded
file at its original timing, ``osc`` OSC over UDP (``/papac/<actor>/hand x y z``).
Samples go to ``tracker/<actor>/hand``; the bridge holds ``alive/tracker/<actor>`` for
each actor it serves, which is how agents know a co-actor is there.
"""

from __future__ import annotations

import argparse
import time
from collections import Counter
from typing import Any

from bridges.tracker.sources.base import TrackerSource, World
from papac_net.argtypes import float_in, identifier, input_file, port
from papac_net.config import load_toml
from papac_net.model import ModelParams
from papac_net.nodes.node import Node, setup_logging
from papac_net.task import load_task_config
from papac_net.wire import contract as c
from papac_net.wire.session import add_zenoh_args

POLL_PERIOD_S = 0.002  # 500 Hz: fine enough for 120 Hz output, light on a shared CPU
AGENT_STALE_S = 0.25


def add_args(p: argparse.ArgumentParser) -> None:
    add_zenoh_args(p)
    p.add_argument("--source", choices=("sim", "replay", "osc"), required=True, help="where the hand samples come from")
    p.add_argument("--actor", type=identifier, default="human", help="the tracked actor's id")
    p.add_argument("--agent", type=identifier, default="papac", help="the agent the simulated human works with")
    p.add_argument("--rate", type=float_in(1, 1000), default=120.0, help="sim: sample rate (Hz), 1..1000")
    p.add_argument("--seed", type=int, default=0, help="sim: seed")
    p.add_argument("--params", type=input_file, default=None, help="sim: model parameters TOML")
    p.add_argument("--layout", type=input_file, default=None, help="sim: layout TOML")
    p.add_argument("--file", type=input_file, default=None, help="replay: CSV with t_s, actor, x_m, y_m, z_m")
    p.add_argument("--loop", action="store_true", help="replay: start again at the end")
    p.add_argument("--osc-host", default="127.0.0.1", help="osc: address to listen on")
    p.add_argument("--osc-port", type=port, default=9000, help="osc: UDP port")
    p.add_argument("-v", "--verbose", action="store_true", help="log at debug level")


def make_source(args: argparse.Namespace) -> TrackerSource:
    if args.source == "sim":
        from bridges.tracker.sources.sim import SimHumanSource

        params = load_toml(ModelParams, args.params)
        return SimHumanSource(args.actor, params, load_task_config(args.layout).layout, args.seed, args.rate)
    if args.source == "replay":
        from bridges.tracker.sources.replay import ReplaySource

        if args.file is None:
            raise SystemExit("error: --source replay needs --file")
        try:
            return ReplaySource(args.file, actor=args.actor, loop=args.loop)
        except (OSError, ValueError) as e:
            raise SystemExit(f"error: {e}") from None
    from bridges.tracker.sources.osc import OscSource

    try:
        return OscSource(args.osc_host, args.osc_port, actors={args.actor})
    except OSError as e:  # the port is taken, or the address is not this host's
        raise SystemExit(f"error: --osc-host/--osc-port {args.osc_host}:{args.osc_port}: {e.strerror or e}") from None


def run(args: argparse.Namespace) -> int:
    setup_logging(args.verbose)
    source = make_source(args)
    node = Node(args, "tracker", args.actor)
    table, agent = args.table, c.validate_id(args.agent, "agent")
    world = World()
    agent_seen = -1e9

    def on_state(key: str, msg: Any) -> None:
        world.apply(msg)

    def on_agent_hand(key: str, msg: Any) -> None:
        nonlocal agent_seen
        p, vel = msg.p, msg.vel or (0.0, 0.0, 0.0)
        world.agent_hand = (p[0], p[1], vel[0], vel[1])
        agent_seen = time.monotonic()

    def on_agent_alive(key: str, alive: bool) -> None:
        world.agent_present = alive

    node.subscribe(c.Kind.TASK_STATE, c.task_state_key(table), on_state)
    node.subscribe(c.Kind.HAND_ACTUAL, c.hand_actual_key(table, agent), on_agent_hand)
    node.watch_liveliness(c.alive_key(table, "agent", agent), on_agent_alive)
    pubs = {args.actor: node.outbox(c.Kind.TRACKER_HAND, c.tracker_hand_key(table, args.actor))}
    node.log.info("tracker bridge: source %s for actor %s", source.name, args.actor)
    if source.name == "osc":
        node.log.info(
            "osc: listening on udp %s for /papac/%s/hand with 3 floats x y z (m) or 6 with vx vy vz (m/s), "
            "table frame (docs/keys.md)",
            source.input_key.removeprefix("osc/"),
            args.actor,
        )
    reported: Counter[str] = Counter()
    next_t = time.monotonic()
    try:
        while not node.stopping.is_set():
            now = time.monotonic()
            if now - agent_seen > AGENT_STALE_S:
                world.agent_hand = None  # stale: the human may not know where it is either
            for s in source.poll(now, world):
                out = pubs.get(s.actor)
                if out is None:
                    continue
                body: dict[str, Any] = {"p": list(s.p)}
                if s.vel is not None:
                    body["vel"] = list(s.vel)
                out.send(**body)
            for reason, n in (source.rejected - reported).items():  # new rejections since the last loop
                node.inbox.reject(source.name, source.input_key, reason, reason=reason, n=n)
                reported[reason] += n
            node.publish_status(now)
            if getattr(source, "finished", False):
                node.log.info("replay finished")
                return 0
            next_t += POLL_PERIOD_S
            if next_t < now:
                next_t = now + POLL_PERIOD_S
            node.sleep_until(next_t)
        return 0
    finally:
        source.close()
        node.close()
