"""``papac osc-out``: PAPAc's hand, the disc, the target and the trial, over OSC to a VR engine.

The way back of ``papac tracker-bridge --source osc``: a VR engine (Unity, Unreal, Godot,
TouchDesigner) that sends the person's hand over OSC gets what it must draw the same way,
without speaking Zenoh or msgpack.  Every frame (``--fps``, default 90 Hz, a headset's
rate) the node sends one OSC bundle to ``--host:--port`` (default 127.0.0.1:9001) with the
latest of each; events are sent as they happen.  Addresses, units and frame are in
docs/vr.md; positions are metres in the table frame (docs/keys.md), never converted here.

- ``/papac/<agent>/hand x y z``: PAPAc's hand, from ``hand/<agent>/actual`` (what the arm or
  avatar did), or its setpoint while no actual hand is heard.
- ``/papac/disc x y z holder``: the disc (holder "" when free); not sent without a disc.
- ``/papac/target index x y``: the current trial's target (index below the ``--layout``'s
  count of targets; a state naming another is refused and counted).
- ``/papac/trial trial block phase completed total``.
- ``/papac/event kind trial actor``: each task event (actor "" when none).
"""

from __future__ import annotations

import argparse
import threading
import time
from typing import Any

from pythonosc.osc_bundle_builder import IMMEDIATELY, OscBundleBuilder
from pythonosc.osc_message_builder import OscMessageBuilder
from pythonosc.udp_client import UDPClient

from papac_net.argtypes import float_in, identifier, input_file, port
from papac_net.nodes.node import Node, setup_logging
from papac_net.task import load_task_config
from papac_net.wire import contract as c
from papac_net.wire.session import add_zenoh_args

ACTUAL_STALE_S = 0.2  # no actual hand for this long: fall back to the setpoint


def add_args(p: argparse.ArgumentParser) -> None:
    add_zenoh_args(p)
    p.add_argument("--agent", type=identifier, default="papac", help="whose hand to send")
    p.add_argument("--host", default="127.0.0.1", help="the VR engine's address (default loopback)")
    p.add_argument("--port", type=port, default=9001, help="the VR engine's OSC UDP port")
    p.add_argument("--layout", type=input_file, default=None, help="layout TOML (default: the shipped one)")
    p.add_argument("--fps", type=float_in(1, 1000), default=90.0, help="bundles per second (the engine's frame rate)")
    p.add_argument("-v", "--verbose", action="store_true", help="log at debug level")


def message(address: str, *args: Any) -> Any:
    """One OSC message (floats as 32-bit floats, strings as strings, ints as ints)."""
    b = OscMessageBuilder(address=address)
    for a in args:
        b.add_arg(a)
    return b.build()


class Latest:
    """The latest of each input, written by Zenoh's threads, read by the frame loop."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.actual: tuple[float, float, float] | None = None
        self.actual_at = -1e9
        self.setpoint: tuple[float, float, float] | None = None
        self.state: Any = None
        self.events: list[Any] = []


def frame(latest: Latest, agent: str, now: float) -> list[Any]:
    """The messages of one frame (and the events since the last), from ``latest``."""
    with latest.lock:
        hand = latest.actual if now - latest.actual_at <= ACTUAL_STALE_S else latest.setpoint
        st, events, latest.events = latest.state, latest.events, []
    out = []
    if hand is not None:
        out.append(message(f"/papac/{agent}/hand", *hand))
    if st is not None:
        if st.disc is not None:
            out.append(message("/papac/disc", *st.disc.p, st.disc.holder or ""))
        if st.target is not None:
            out.append(message("/papac/target", st.target.index, *st.target.p))
        out.append(message("/papac/trial", st.trial, st.block, st.phase, st.trials_completed, st.trials_total))
    out += [message("/papac/event", e.kind, e.trial, e.actor or "") for e in events]
    return out


def run(args: argparse.Namespace) -> int:
    setup_logging(args.verbose)
    n_targets = load_task_config(args.layout).layout.n_targets
    node = Node(args, "viewer", "osc-out")
    table, agent = args.table, args.agent
    latest = Latest()

    def on_actual(key: str, msg: Any) -> None:
        with latest.lock:
            latest.actual, latest.actual_at = msg.p, time.monotonic()

    def on_setpoint(key: str, msg: Any) -> None:
        with latest.lock:
            latest.setpoint = msg.p

    def on_state(key: str, msg: Any) -> None:
        # The wire bounds the index loosely; the layout is the truth for what an engine draws.
        if msg.target is not None and not 0 <= msg.target.index < n_targets:
            detail = f"target.index = {msg.target.index} outside this layout's 0..{n_targets - 1}"
            node.inbox.reject(c.Kind.TASK_STATE, key, detail, reason="layout")
            return
        with latest.lock:
            latest.state = msg

    def on_event(key: str, msg: Any) -> None:
        with latest.lock:
            latest.events.append(msg)

    node.subscribe(c.Kind.HAND_ACTUAL, c.hand_actual_key(table, agent), on_actual)
    node.subscribe(c.Kind.AGENT_SETPOINT, c.agent_setpoint_key(table, agent), on_setpoint)
    node.subscribe(c.Kind.TASK_STATE, c.task_state_key(table), on_state)
    node.subscribe(c.Kind.TASK_EVENTS, c.task_events_key(table), on_event)
    client = UDPClient(args.host, args.port)
    node.log.info("osc-out: sending %s's hand, the disc, the target and the trial to udp %s:%d at %.0f Hz "
                  "(docs/vr.md)", agent, args.host, args.port, args.fps)  # fmt: skip
    period, next_t, sent = 1.0 / args.fps, time.monotonic(), 0
    try:
        while not node.stopping.is_set():
            now = time.monotonic()
            msgs = frame(latest, agent, now)
            if msgs:
                bundle = OscBundleBuilder(IMMEDIATELY)
                for m in msgs:
                    bundle.add_content(m)
                try:
                    client.send(bundle.build())
                    sent += 1
                except OSError as e:  # nobody listening yet (ICMP refused): the engine may start later
                    node.log.debug("osc-out: %s", e)
            node.publish_status(now)
            next_t += period
            if next_t < now:
                next_t = now + period
            node.sleep_until(next_t)
        return 0
    finally:
        node.log.info("osc-out: %d bundles sent", sent)
        node.close()
