"""``papac ctl``: pause, resume or abort a table's session (the experimenter's controls).

Publishes one command on ``papac/<table>/task/control`` and waits up to ``--timeout``
seconds for the task node's acknowledgement on ``task/events`` (``paused``, ``resumed``,
``aborted`` with ``actor`` = ``--by``), printing it.  Until it comes the command is sent
again every ``--repeat`` s (the commands are idempotent; the first may go out before the
route to the task exists).  Exits 0 when acknowledged, 1 when not.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from typing import Any

from papac_net.argtypes import float_in, identifier
from papac_net.wire import contract as c
from papac_net.wire.codec import Inbox, Outbox
from papac_net.wire.session import add_zenoh_args, session_from_args

ACK = {"pause": "paused", "resume": "resumed", "abort": "aborted"}


def add_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("command", choices=tuple(ACK), help="what the task should do (between trials)")
    add_zenoh_args(p)
    p.add_argument("--by", type=identifier, default="experimenter", help="who sends it (echoed in the acknowledgement)")
    p.add_argument("--note", default=None, help="why, for the task's log (at most 256 characters)")
    p.add_argument(
        "--timeout", type=float_in(0, 3600, lo_open=True), default=10.0, help="give up after this many seconds"
    )
    p.add_argument(
        "--repeat", type=float_in(0.01, 60), default=0.5, help="re-send the command this often until acknowledged (s)"
    )


def run(args: argparse.Namespace) -> int:
    if args.note is not None and len(args.note) > 256:
        print("papac ctl: --note: at most 256 characters", file=sys.stderr)
        return 2
    table = c.validate_id(args.table, "table")
    want = ACK[args.command]
    got: list[Any] = []
    acked = threading.Event()

    def on_event(key: str, msg: Any) -> None:
        if msg.kind == want and msg.actor == args.by:
            got.append(msg)
            acked.set()

    session = session_from_args(args)
    inbox = Inbox()
    sub = session.declare_subscriber(c.task_events_key(table), inbox.callback(c.Kind.TASK_EVENTS, on_event))
    pub = session.declare_publisher(c.task_control_key(table))
    out = Outbox(c.Kind.TASK_CONTROL, pub.put)
    body: dict[str, Any] = {"command": args.command, "by": args.by}
    if args.note:
        body["note"] = args.note
    deadline = time.monotonic() + args.timeout
    try:
        while not acked.is_set() and time.monotonic() < deadline:
            out.send(**body)
            acked.wait(min(args.repeat, max(0.0, deadline - time.monotonic())))
    finally:
        sub.undeclare()
        pub.undeclare()
        session.close()
    if not acked.is_set():
        print(f"papac ctl: no acknowledgement of {args.command!r} on table {table!r} within {args.timeout:g} s")
        return 1
    print(f"{want} (table {table}, trial {got[0].trial}, by {args.by})")
    return 0
