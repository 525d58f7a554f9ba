"""What every node shares: a Zenoh session, a liveliness token, strict inputs, a status
key, a fixed-rate clock, a scheduling priority by role and a clean shutdown on
SIGINT/SIGTERM."""

from __future__ import annotations

import argparse
import logging
import os
import signal
import threading
import time
from collections.abc import Callable
from typing import Any

import zenoh

from papac_net.wire import contract as c
from papac_net.wire.codec import Inbox, Outbox
from papac_net.wire.session import session_from_args

log = logging.getLogger("papac.node")


def setup_logging(verbose: bool = False) -> None:
    logging.basicConfig(
        level=logging.DEBUG if verbose else logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s"
    )


#: How often a node waiting for something says so (s).
WAIT_LOG_S = 5.0

#: Niceness per role (-20..19, lower runs first).  The links of the control loop run
#: ahead of everything else on the machine: the agent's setpoints (the motion bridge
#: brakes when they are 0.1 s apart), the tracker's samples (the bridge's separation
#: monitoring assumes the worst of a hand it has not seen for 0.1 s) and the bridge's
#: own input threads.  On a shared 2-core machine a nice-0 agent missed its period by
#: 0.1-0.7 s under load (docs/fidelity.md).  Roles not named keep the default 0.
ROLE_NICENESS = {"agent": -10, "tracker": -10, "bridge": -10}


def set_niceness(nice: int) -> bool:
    """Give every thread of this process niceness ``nice``; True if it could.

    On Linux niceness is per thread and a new thread inherits its creator's, so this
    covers the threads Zenoh has started and the ones it starts later.  A negative
    value needs CAP_SYS_NICE: without it nothing changes (False)."""
    try:
        tids = [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:
        tids = [0]
    for tid in tids:
        try:
            os.setpriority(os.PRIO_PROCESS, tid, nice)
        except ProcessLookupError:
            continue  # a thread that has just ended
        except OSError:  # PermissionError: no CAP_SYS_NICE
            return False
    return True


class Node:
    """A Zenoh peer playing one ``role`` under one ``id`` on one table.

    It says what it does: the session's endpoints when it opens, every other node of the
    table as it appears and vanishes (their liveliness tokens), and every
    :data:`WAIT_LOG_S` while it has no peer at all or has not yet heard what a
    subscription ``waits_for``.
    """

    def __init__(self, args: argparse.Namespace, role: str, id: str, hold_token: bool = True) -> None:
        """``hold_token=False``: the liveliness token is not declared now but by
        :meth:`hold_token` (a web page's player is at the table only while it plays)."""
        self.table, self.role, self.id = args.table, role, c.validate_id(id, "id")
        self.log = logging.getLogger(f"papac.{role}")
        nice = ROLE_NICENESS.get(role)
        # Before the session (its threads inherit it) and after (threads it started from
        # threads that did not have it yet).
        if nice is not None and not set_niceness(nice):
            self.log.info("running at the default priority (niceness %d needs CAP_SYS_NICE)", nice)
        self.session = session_from_args(args)
        if nice is not None:
            set_niceness(nice)
        self.inbox = Inbox(logger=self.log)
        self.started = time.monotonic()
        self.stopping = threading.Event()
        self._subs: list[Any] = []
        self._token: Any = None
        self.hold_token(hold_token)
        self._status = self.outbox(c.Kind.NODE_STATUS, c.node_status_key(self.table, role, self.id))
        self._next_status = 0.0
        self._connect = list(getattr(args, "connect", None) or []) or ["the configured endpoints"]
        self._waiting: dict[str, str] = {}  # key -> what the node waits for on it
        self._next_wait_log = self.started + WAIT_LOG_S
        self._me = c.alive_key(self.table, role, self.id)
        self.watch_liveliness(c.key_pattern(c.Kind.ALIVE, self.table), self._on_node)
        self.log.info("%s %s on table %s: up", role, self.id, self.table)
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._on_signal)

    def _on_signal(self, signum: int, frame: Any) -> None:
        self.stopping.set()

    # ------------------------------------------------------------- plumbing
    def outbox(self, kind: c.Kind, key: str, **options: Any) -> Outbox:
        """A publisher for ``kind`` on ``key`` that owns its seq (``options``: zenoh's
        ``declare_publisher`` options, e.g. ``express=True``)."""
        pub = self.session.declare_publisher(key, **options)
        self._subs.append(pub)
        return Outbox(kind, pub.put)

    def subscribe(
        self, kind: c.Kind, key_expr: str, on_message: Callable[[str, Any], None], waits_for: str | None = None
    ) -> None:
        """Strictly decoded subscription: ``on_message(key, msg)`` gets the kind's typed
        message; rejects are counted per key, never delivered; a raising ``on_message``
        is counted in ``errors`` and logged, never fatal.  ``waits_for`` (a concrete key):
        what the node cannot work without, logged every few seconds until it arrives."""
        self._subs.append(self.session.declare_subscriber(key_expr, self.inbox.callback(kind, on_message)))
        if waits_for is not None:
            self._waiting[key_expr] = waits_for

    def _on_node(self, key: str, alive: bool) -> None:
        if key == self._me:
            return
        parsed = c.parse_key(key)
        who = f"{parsed[1]['role']} {parsed[1]['id']}" if parsed else key
        if alive:
            self.log.info("%s is here", who)
        else:
            self.log.warning("%s is gone", who)

    def _say_what_is_missing(self, now: float) -> None:
        if now < self._next_wait_log:
            return
        self._next_wait_log = now + WAIT_LOG_S
        if not any(True for _ in self.session.info.peers_zid()):
            self.log.warning("no peer yet: still trying %s", ", ".join(self._connect))
        for key, what in list(self._waiting.items()):
            if self.inbox.age(key) is not None:
                del self._waiting[key]
            else:
                self.log.info("waiting for %s (%s)", what, key)

    def watch_liveliness(self, key_expr: str, on_change: Callable[[str, bool], None]) -> None:
        """Call ``on_change(key, alive)`` as tokens matching ``key_expr`` come and go."""

        def cb(sample: Any) -> None:
            on_change(str(sample.key_expr), sample.kind != zenoh.SampleKind.DELETE)

        self._subs.append(self.session.liveliness().declare_subscriber(key_expr, cb, history=True))

    def publish_status(self, now: float) -> None:
        """The node's health at 1 Hz (call every loop; it rate-limits itself)."""
        if now < self._next_status:
            return
        self._next_status = now + 1.0
        self._say_what_is_missing(now)
        self._status.send(
            accepted=self.inbox.accepted_counts(),
            rejected=self.inbox.rejected_counts(),
            errors=self.inbox.error_counts(),
            uptime_s=now - self.started,
        )

    def sleep_until(self, t: float) -> None:
        """Sleep until monotonic time ``t`` (or until asked to stop)."""
        dt = t - time.monotonic()
        if dt > 0:
            self.stopping.wait(dt)

    def close(self) -> None:
        for s in reversed(self._subs):
            try:
                s.undeclare()
            except Exception:  # already gone with the session: nothing left to release
                pass
        try:
            self.hold_token(False)
        finally:
            self.session.close()

    def hold_token(self, on: bool) -> None:
        """Declare (True) or undeclare (False) this node's ``alive/<role>/<id>`` token."""
        if on and self._token is None:
            self._token = self.session.liveliness().declare_token(c.alive_key(self.table, self.role, self.id))
        elif not on and self._token is not None:
            token, self._token = self._token, None
            token.undeclare()
