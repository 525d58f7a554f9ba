"""What every node shares: a Zenoh session, a liveliness token, strict inputs, a status
key, a fixed-rate clock, a scheduling priority by role and a clean shutdown on
SIGINT/SIGTERM."""

from __future__ import annotations

import argparse
import contextlib
import logging
import os
import signal
import threading
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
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

#: How long a node waits for its Zenoh session to close (s) before it leaves without it.
#: A close takes 0.15-0.22 s here; once, in a full test run, the task node's took more
#: than 15 s after SIGINT, and a supervisor waiting for the node to exit would have
#: waited with it.
CLOSE_TIMEOUT_S = 5.0

#: Scheduling per role.  The links of the control loop run ahead of everything else on
#: the machine: the agent's setpoints (the motion bridge brakes when they are 0.1 s
#: apart), the tracker's samples (the bridge's separation monitoring assumes the worst of
#: a hand it has not seen for 0.1 s) and the bridge's input threads.  Every thread of
#: those nodes, Zenoh's included, runs round-robin real-time at ROLE_REALTIME (below the
#: motion bridge's own loop, SCHED_FIFO 50), else at ROLE_NICENESS; others keep the
#: default.  Measured on a shared 2-core machine (docs/fidelity.md): at nice 0 the
#: agent's setpoints came up to 0.7 s apart under load, at nice -10 still up to 0.2 s.
ROLE_REALTIME = {"agent": 10, "tracker": 10, "bridge": 10}
#: A node's loop thread runs this much above its other threads (Node.raise_loop_priority):
#: between equal real-time priorities nothing preempts, so a loop woken while one of
#: Zenoh's callback threads runs (or holds the GIL) waited up to a round-robin slice
#: (100 ms): setpoints 124 ms apart at RR 10 throughout.
LOOP_ABOVE = 2
ROLE_NICENESS = {"agent": -10, "tracker": -10, "bridge": -10}
#: Off the control loop, a process yields: the task node, and the demo's own checker of
#: the command stream (:func:`call_yielding`).  Raising one's niceness needs no privilege,
#: so on a machine that grants neither of the above this is what still leaves the loop's
#: links the CPU.  Measured without CAP_SYS_NICE on a busy host (docs/performance.md,
#: "Scheduling"): the bridge missed 37% of its periods with the demo's checker and the
#: task at nice 0, 1.1% with them at 10; a 32-trial sim-arm run's protective stops 10 -> 0.
YIELD_NICENESS = 10
ROLE_YIELD = {"task": YIELD_NICENESS}


def _threads() -> list[int]:
    try:
        return [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:
        return [0]


def set_niceness(nice: int) -> bool:
    """Give every thread of this process niceness ``nice``; True if it could.

    On Linux niceness is per thread and a new thread inherits its creator's, so this
    covers the threads Zenoh has started and the ones it starts later.  A negative
    value needs CAP_SYS_NICE: without it nothing changes (False)."""
    for tid in _threads():
        try:
            os.setpriority(os.PRIO_PROCESS, tid, nice)
        except ProcessLookupError:
            continue  # a thread that has just ended
        except OSError:  # PermissionError: no CAP_SYS_NICE
            return False
    return True


def set_realtime(priority: int) -> bool:
    """Run every thread of this process SCHED_RR at ``priority`` (1-99); True if it could.

    Per thread and inherited like niceness.  The kernel's real-time throttling (5% of
    every second left to the others by default) bounds what a runaway thread can take.
    Needs CAP_SYS_NICE: without it nothing changes (False)."""
    if not hasattr(os, "sched_setscheduler"):
        return False
    for tid in _threads():
        try:
            os.sched_setscheduler(tid, os.SCHED_RR, os.sched_param(priority))
        except ProcessLookupError:
            continue
        except OSError:
            return False
    return True


def call_yielding(fn: Callable[..., Any], *args: Any, nice: int = YIELD_NICENESS, **kwargs: Any) -> Any:
    """``fn(*args, **kwargs)`` called on a new thread at niceness ``nice``; its result (or
    its exception, raised here).  The threads ``fn`` starts inherit that niceness: Zenoh's,
    when it opens the process's first session, and the thread a subscription's Python
    callback runs on, started where the subscriber is declared.  The caller's own thread,
    and the processes it starts later, keep theirs."""

    def call() -> Any:
        with contextlib.suppress(OSError):  # (raising niceness is always allowed; a sandbox may refuse)
            os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), nice)
        return fn(*args, **kwargs)

    with ThreadPoolExecutor(max_workers=1, thread_name_prefix="yielding") as pool:
        return pool.submit(call).result()


def returns_within(fn: Callable[[], Any], timeout_s: float) -> bool:
    """Call ``fn`` on a daemon thread; True if it returned within ``timeout_s`` (s).

    For a Zenoh session's close (:data:`CLOSE_TIMEOUT_S`): one still running after that
    is left to itself, and the caller goes on without it."""
    done = threading.Event()

    def call() -> None:
        try:
            fn()
        finally:
            done.set()

    threading.Thread(target=call, name="zenoh-close", daemon=True).start()
    return done.wait(timeout_s)


def raise_priority(role: str) -> str | None:
    """Apply the role's scheduling (:data:`ROLE_REALTIME`, else :data:`ROLE_NICENESS`) to
    every thread; returns what was applied ("rr 10", "nice -10"), None if nothing."""
    rt, nice = ROLE_REALTIME.get(role), ROLE_NICENESS.get(role)
    if rt is not None and set_realtime(rt):
        return f"rr {rt}"
    if nice is not None and set_niceness(nice):
        return f"nice {nice}"
    return None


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
        # Before the session (its threads inherit it) and after (threads it started from
        # threads that did not have it yet).
        wanted = role in ROLE_REALTIME or role in ROLE_NICENESS
        if wanted and raise_priority(role) is None:
            self.log.info("running at the default priority (a higher one needs CAP_SYS_NICE)")
        if role in ROLE_YIELD:
            set_niceness(ROLE_YIELD[role])
        self.session = session_from_args(args)
        self._realtime = wanted and raise_priority(role) == f"rr {ROLE_REALTIME.get(role)}"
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

    def raise_loop_priority(self) -> None:
        """Run the calling thread (the node's loop) :data:`LOOP_ABOVE` above the node's
        other threads, if they run real-time.  Call it once everything is declared and
        just before the loop: threads started by this one from then on inherit it."""
        if self._realtime:
            with contextlib.suppress(OSError):  # (pid 0: this thread only)
                os.sched_setscheduler(0, os.SCHED_RR, os.sched_param(ROLE_REALTIME[self.role] + LOOP_ABOVE))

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
        # A client's company is its router (routers_zid), a peer's the other peers.
        info = self.session.info
        if not any(True for _ in info.peers_zid()) and not any(True for _ in info.routers_zid()):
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
        """Undeclare everything and close the session, for at most :data:`CLOSE_TIMEOUT_S`.

        A close still running then is left to itself: the node logs it and ends its
        process with status 0, its work done (records are fsynced as they are written),
        rather than hang its supervisor."""
        if not returns_within(self._close, CLOSE_TIMEOUT_S):
            self.log.error("the zenoh session did not close within %.0f s: leaving without it", CLOSE_TIMEOUT_S)
            logging.shutdown()
            os._exit(0)

    def _close(self) -> None:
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
