"""``papac tracker-bridge``: publish a tracker source's hand samples on the network.

``--source sim`` runs the simulated human (closing the loop through the network: it
perceives ``task/state`` and the agent's ``hand/<id>/actual``; while the agent's motion
bridge publishes ``bridge/<id>/state``, a robot arm moves that hand and the person avoids
it), ``replay`` a recorded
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
from papac_net import plugins
from papac_net.argtypes import identifier
from papac_net.nodes.agent_node import keep_out_from_wire
from papac_net.nodes.node import Node, setup_logging
from papac_net.wire import contract as c
from papac_net.wire.session import add_zenoh_args

POLL_PERIOD_S = 0.002  # 500 Hz: fine enough for 120 Hz output, light on a shared CPU
AGENT_STALE_S = 0.25
BRIDGE_STALE_S = 0.25  # the bridge publishes its state at 50 Hz


def add_args(p: argparse.ArgumentParser) -> None:
    add_zenoh_args(p)
    names = plugins.names("papac.tracker_sources")
    p.add_argument(
        "--source", choices=names, required=True, help="where the hand samples come from (tracker-source plug-ins)"
    )
    p.add_argument("--actor", type=identifier, default="human", help="the tracked actor's id")
    p.add_argument("--agent", type=identifier, default="papac", help="the agent the simulated human works with")
    p.add_argument("-v", "--verbose", action="store_true", help="log at debug level")
    for name in names:  # each source adds its own options
        add = getattr(plugins.load("papac.tracker_sources", name), "add_args", None)
        if add is not None:
            add(p.add_argument_group(f"source {name}"))


def make_source(args: argparse.Namespace) -> TrackerSource:
    """The tracker-source plug-in ``--source`` (entry point group ``papac.tracker_sources``:
    a module with ``make(args) -> TrackerSource`` and optionally ``add_args(group)``)."""
    try:
        return plugins.load("papac.tracker_sources", args.source).make(args)
    except (OSError, ValueError) as e:  # a bad file, a port in use: by name, no traceback
        raise SystemExit(f"error: --source {args.source}: {e}") from None


def run(args: argparse.Namespace) -> int:
    setup_logging(args.verbose)
    source = make_source(args)
    node = Node(args, "tracker", args.actor)
    table, agent = args.table, c.validate_id(args.agent, "agent")
    world = World()
    agent_seen = -1e9
    bridge_seen = -1e9

    def on_state(key: str, msg: Any) -> None:
        world.apply(msg)

    def on_agent_hand(key: str, msg: Any) -> None:
        nonlocal agent_seen
        p, vel = msg.p, msg.vel or (0.0, 0.0, 0.0)
        world.agent_hand = (p[0], p[1], vel[0], vel[1])
        agent_seen = time.monotonic()

    def on_agent_alive(key: str, alive: bool) -> None:
        world.agent_present = alive

    def on_bridge(key: str, msg: Any) -> None:
        nonlocal bridge_seen
        bridge_seen = time.monotonic()  # an arm is at the table, whatever its zone says
        try:
            world.keep_out = keep_out_from_wire(msg.keep_out)
        except ValueError as e:  # well-formed on the wire but not a zone (e.g. a zero tail)
            world.keep_out = None
            node.inbox.reject(c.Kind.BRIDGE_STATE, key, str(e))

    node.subscribe(c.Kind.TASK_STATE, c.task_state_key(table), on_state, waits_for="the task's state")
    node.subscribe(c.Kind.HAND_ACTUAL, c.hand_actual_key(table, agent), on_agent_hand)
    node.watch_liveliness(c.alive_key(table, "agent", agent), on_agent_alive)
    node.subscribe(c.Kind.BRIDGE_STATE, c.bridge_state_key(table, agent), on_bridge)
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
    node.raise_loop_priority()  # the samples' clock runs ahead of the callbacks
    next_t = time.monotonic()
    try:
        while not node.stopping.is_set():
            now = time.monotonic()
            if now - agent_seen > AGENT_STALE_S:
                world.agent_hand = None  # stale: the human may not know where it is either
            world.bridged = now - bridge_seen <= BRIDGE_STALE_S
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
