"""papac web: the table in a browser, and a person at it (a tracker for one actor).

The Zenoh side of the web node.  It mirrors what a page draws (task state and events,
the agent's setpoint, state and actual hand, the motion bridge's state and command) and,
while a page plays, is the actor's tracker: the page's hand samples go out on
``tracker/<actor>/hand`` and ``alive/tracker/<actor>`` is held only while that page is
connected, visible and focused.  The HTTP and WebSocket side is ``server.py``.
"""

from __future__ import annotations

import argparse
import asyncio
import secrets
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import asdict
from typing import Any

import msgspec

from papac_net.argtypes import float_in, identifier, input_file, port
from papac_net.nodes.node import Node, setup_logging
from papac_net.task import load_task_config
from papac_net.wire import contract as c
from papac_net.wire.codec import WireError, decode
from papac_net.wire.session import add_zenoh_args

#: An actual hand older than this (s, arrival clock) gives way to the setpoint on the page.
ACTUAL_STALE_S = 0.25
#: Events kept for the next frame when no page reads them.
MAX_PENDING_EVENTS = 256
LAYOUT_QUERY_TIMEOUT_S = 1.0


def _plain(msg: Any) -> Any:
    """A decoded message as JSON-ready builtins (absent optional fields left out)."""
    return msgspec.to_builtins(msg)


class Mirror:
    """The latest of everything the page draws, filled by Zenoh callbacks (any thread).

    ``version`` goes up on every change, so the frame loop sends only when something
    moved (coalescing: a page gets at most one frame per display tick).
    """

    def __init__(self, layout: dict[str, Any]) -> None:
        self._lock = threading.Lock()
        self.version = 0
        self.layout = layout
        self.state: dict[str, Any] | None = None
        self.agent_setpoint: list[float] | None = None
        self.agent_actual: list[float] | None = None
        self._actual_at = -1e9
        self.agent_state: dict[str, Any] | None = None
        self.bridge_state: dict[str, Any] | None = None
        self.bridge_command: list[float] | None = None
        self.events: deque[dict[str, Any]] = deque(maxlen=MAX_PENDING_EVENTS)

    def update(self, **fields: Any) -> None:
        with self._lock:
            for name, value in fields.items():
                setattr(self, name, value)
            if "agent_actual" in fields:
                self._actual_at = time.monotonic()
            self.version += 1

    def add_event(self, event: dict[str, Any]) -> None:
        with self._lock:
            self.events.append(event)
            self.version += 1

    def frame(self) -> dict[str, Any]:
        """One display frame (and the pending events, which it takes)."""
        with self._lock:
            fresh = time.monotonic() - self._actual_at <= ACTUAL_STALE_S
            hand = self.agent_actual if fresh and self.agent_actual else self.agent_setpoint
            events = list(self.events)
            self.events.clear()
            return {
                "type": "frame",
                "state": self.state,
                "agent_hand": hand,
                "agent_hand_from": "actual" if fresh and self.agent_actual else "setpoint",
                "agent_state": self.agent_state,
                "bridge": self.bridge_state,
                "bridge_command": self.bridge_command,
                "events": events,
            }


class WebNode(Node):
    """The Zenoh peer behind ``papac web`` (role tracker, id the player's actor).

    Unlike other nodes it does not hold its liveliness token for its whole life: the
    token says a person is at the table, so it is declared by :meth:`set_playing`.
    """

    def __init__(self, args: argparse.Namespace, actor: str, agent: str) -> None:
        super().__init__(args, "tracker", actor, hold_token=False)  # declared by set_playing
        self.actor, self.agent = actor, c.validate_id(agent, "agent")
        self._playing = False
        self._play_lock = threading.Lock()
        cfg = load_task_config(args.layout)
        self.mirror = Mirror({"layout": asdict(cfg.layout), "protocol": asdict(cfg.protocol)})
        self.hand_out = self.outbox(c.Kind.TRACKER_HAND, c.tracker_hand_key(self.table, actor), express=True)
        self.on_setpoint: Callable[[int, list[float]], None] | None = None
        # Page sample id for each tracker seq still awaiting the agent's answer.
        self._pending: dict[int, int] = {}
        self._pending_lock = threading.Lock()
        self._last_src = -1
        t = self.table
        m = self.mirror
        self.subscribe(c.Kind.TASK_STATE, c.task_state_key(t), lambda k, msg: m.update(state=_plain(msg)))
        self.subscribe(c.Kind.TASK_EVENTS, c.task_events_key(t), lambda k, msg: m.add_event(_plain(msg)))
        self.subscribe(c.Kind.AGENT_SETPOINT, c.agent_setpoint_key(t, self.agent), self._setpoint)
        self.subscribe(
            c.Kind.AGENT_STATE, c.agent_state_key(t, self.agent), lambda k, msg: m.update(agent_state=_plain(msg))
        )
        self.subscribe(
            c.Kind.HAND_ACTUAL, c.hand_actual_key(t, self.agent), lambda k, msg: m.update(agent_actual=list(msg.p))
        )
        self.subscribe(
            c.Kind.BRIDGE_STATE, c.bridge_state_key(t, self.agent), lambda k, msg: m.update(bridge_state=_plain(msg))
        )
        self.subscribe(
            c.Kind.BRIDGE_COMMAND,
            c.bridge_command_key(t, self.agent),
            lambda k, msg: m.update(bridge_command=list(msg.p)),
        )

    # ------------------------------------------------------------------ layout
    def query_layout(self) -> bool:
        """Ask the task for its layout (``task/layout``); True if one arrived.  Until
        then the page gets the layout file this node was started with."""
        try:
            replies = self.session.get(c.task_layout_key(self.table), timeout=LAYOUT_QUERY_TIMEOUT_S)
            for reply in replies:
                ok = getattr(reply, "ok", None)
                if ok is None:
                    continue
                try:
                    msg = decode(c.Kind.TASK_LAYOUT, ok.payload.to_bytes())
                except WireError as e:
                    self.inbox.reject(c.Kind.TASK_LAYOUT, c.task_layout_key(self.table), str(e))
                    continue
                if isinstance(msg.content.get("layout"), dict):
                    self.mirror.update(layout=msg.content)
                    return True
        except Exception as e:  # noqa: BLE001 - no task yet; the local layout stands
            self.log.debug("layout query failed: %s", e)
        return False

    # ------------------------------------------------------------------ player
    def set_playing(self, playing: bool) -> None:
        """Hold (True) or drop (False) ``alive/tracker/<actor>``: a person is at the table."""
        with self._play_lock:
            if playing == self._playing:
                return
            self.hold_token(playing)
            self._playing = playing
        self.log.info("player %s: %s", self.actor, "at the table" if playing else "gone")

    @property
    def playing(self) -> bool:
        return self._playing

    def send_hand(self, page_id: int, p: tuple[float, float, float], vel: tuple[float, float, float]) -> None:
        """Publish one checked hand sample on ``tracker/<actor>/hand``."""
        with self._pending_lock:
            seq = self.hand_out.next_seq
            if page_id >= 0:
                if len(self._pending) > 256:  # answers that never came (agent gone): forget them
                    self._pending.clear()
                self._pending[seq] = page_id
            self.hand_out.send(p=list(p), vel=list(vel))

    def _setpoint(self, key: str, msg: Any) -> None:
        p = list(msg.p)
        self.mirror.update(agent_setpoint=p)
        src = msg.src_seq
        if src != self._last_src and src >= 0:
            self._last_src = src
            with self._pending_lock:
                page_id = self._pending.pop(src, None)
                for old in [s for s in self._pending if s < src]:
                    del self._pending[old]
            if page_id is not None and self.on_setpoint is not None:
                self.on_setpoint(page_id, p)

    def count_refused(self, what: str, detail: str) -> None:
        """Count a refused page message or connection in this node's status (``web/<what>``)."""
        self.inbox.reject("tracker_hand", f"web/{what}", detail)

    def close(self) -> None:
        self.set_playing(False)
        super().close()


def add_args(p: argparse.ArgumentParser) -> None:
    add_zenoh_args(p)
    p.add_argument("--host", default="127.0.0.1", help="HTTP address (default loopback; anything else is logged)")
    p.add_argument("--port", type=port, default=8000, help="HTTP and WebSocket port")
    p.add_argument("--actor", type=identifier, default="human", help="the actor a player's hand is")
    p.add_argument("--agent", type=identifier, default="papac", help="the agent whose hand is drawn")
    p.add_argument("--token", default=None, help="the player's token (default: a random one, printed in the URL)")
    p.add_argument(
        "--layout", type=input_file, default=None, help="layout TOML until the task answers (default: shipped)"
    )
    p.add_argument("--rate", type=float_in(1, 240), default=60.0, help="frames a second to each page")
    p.add_argument("-v", "--verbose", action="store_true", help="log at debug level")


def run(args: argparse.Namespace) -> int:
    from papac_net.web.server import WebServer

    setup_logging(args.verbose)
    token = args.token or secrets.token_urlsafe(16)
    node = WebNode(args, c.validate_id(args.actor, "actor"), args.agent)
    try:
        server = WebServer(node, args.host, args.port, token, rate_hz=args.rate)
        asyncio.run(server.serve())
    finally:
        node.close()
    return 0
