"""papac router: a Zenoh router every node of the router topology connects to as a client.

zenoh-python's own router (no separate daemon), opened through
:mod:`papac_net.wire.session`: multicast scouting off, listening on
``tcp/127.0.0.1:7448`` by default (deploy/zenoh-router.json5 holds the same values).
Start the nodes with ``--zenoh-config deploy/zenoh-client.json5`` (docs/keys.md,
"Zenoh configuration").  The router logs every session that connects and disconnects
(its Zenoh id, what it is and its address) and exits 0 on SIGINT or SIGTERM, closing
the session (which drops every client's link at once, so clients notice at once rather
than after their lease).
"""

from __future__ import annotations

import argparse
import json
import logging
import re
import signal
import sys
import threading
from typing import Any

import zenoh

from papac_net.nodes.node import setup_logging
from papac_net.wire import session as ws

log = logging.getLogger("papac.router")


def add_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("zenoh")
    g.add_argument(
        "--zenoh-config",
        metavar="FILE",
        default=None,
        help="zenoh JSON5 config in router mode (default: built in, same as deploy/zenoh-router.json5); "
        "multicast scouting is always off",
    )
    g.add_argument(
        "--listen",
        metavar="ENDPOINT",
        action="append",
        default=None,
        help=f"endpoint to listen on, repeatable; replaces the config's (default {ws.ROUTER_ENDPOINT})",
    )
    g.add_argument(
        "--connect",
        metavar="ENDPOINT",
        action="append",
        default=None,
        help="another router to connect to, repeatable; replaces the config's (default: none)",
    )
    p.add_argument("-v", "--verbose", action="store_true", help="log at debug level")


def _peer(zid: str, session: zenoh.Session) -> str:
    """``<zid> (<what>) from <address>`` for a session connected to the router."""
    what = next((str(t.whatami).split(".")[-1].lower() for t in session.info.transports() if str(t.zid) == zid), "?")
    where = [f"{link.dst}" for link in session.info.links() if str(link.zid) == zid]
    return f"{zid} ({what}) from {', '.join(where) or 'an unknown address'}"


def _oneline(e: Exception) -> str:
    # zenoh's JSON5 errors wrap the useful sentence in a Rust debug print.
    text = str(e)
    m = re.search(r'Json5Err\(Message \{ msg: "(.*?)", location', text)
    return text[: m.start()] + m.group(1) if m else text


def open_router(args: argparse.Namespace) -> tuple[zenoh.Session, list[str]]:
    """The router's session and the endpoints it listens on.

    A config it cannot use ends the process with one line naming the option: exit 2
    for a bad file or endpoint (a file not in router mode, multicast on, a malformed
    endpoint), 1 when the session cannot open (a port in use)."""
    try:
        cfg = ws.build_config(args.zenoh_config, args.connect, args.listen, ws.ROUTER_DEFAULTS)
        mode = json.loads(cfg.get_json("mode"))
        if mode != "router":
            raise ws.ZenohConfigError(
                f'--zenoh-config {args.zenoh_config}: mode is {mode!r}; papac router needs mode "router"'
            )
    except ws.ZenohConfigError as e:
        print(f"error: {_oneline(e)}", file=sys.stderr)
        raise SystemExit(2) from None
    try:
        session = ws.open_session(args.zenoh_config, args.connect, args.listen, ws.ROUTER_DEFAULTS)
    except ws.ZenohConfigError as e:
        print(f"error: {_oneline(e)}", file=sys.stderr)
        raise SystemExit(1) from None
    listening = json.loads(cfg.get_json("listen/endpoints"))
    if isinstance(listening, dict):  # a {router, peer, client} map
        listening = listening.get("router") or []
    return session, [str(e) for e in listening]


def run(args: argparse.Namespace) -> int:
    setup_logging(args.verbose)
    stopping = threading.Event()

    def on_signal(signum: int, frame: Any) -> None:
        stopping.set()

    # Installed before the session opens, so a signal during start-up still ends cleanly.
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, on_signal)
    session, listening = open_router(args)
    # Transport events: one per session that connects or goes (a session may have
    # several links; its address is logged from the links open when it connects).
    known: dict[str, str] = {}

    def on_transport(event: Any) -> None:
        zid = str(event.transport.zid)
        if event.kind == zenoh.SampleKind.PUT:
            known[zid] = _peer(zid, session)
            log.info("connected: %s", known[zid])
        else:
            log.info("disconnected: %s", known.pop(zid, zid))

    listener = session.info.declare_transport_events_listener(on_transport, history=True)
    log.info("router %s: listening on %s", session.zid(), ", ".join(listening) or "nothing")
    try:
        while not stopping.wait(0.5):
            pass
    finally:
        log.info("router %s: stopping (%d connected)", session.zid(), len(known))
        listener.undeclare()
        session.close()
    return 0
