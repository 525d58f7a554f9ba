"""``papac replay``: a recording's ``papac/...`` channels back on the network.

Every message of a channel whose topic is a papac key is put again, payload bytes
unchanged, at its original receive time (log time) offset from the first, divided by
``--speed``; keys are rewritten to ``--table``.  The Foxglove and liveliness channels are
not replayed (replay holds no liveliness tokens).  A viewer, ``papac report`` or a new
agent can then run against a session that happened before.
"""

from __future__ import annotations

import argparse
import json
import logging
import signal
import threading
import time
from collections.abc import Iterable

from mcap.records import Channel, Message

from papac_net.argtypes import float_in, input_file
from papac_net.nodes.node import setup_logging
from papac_net.record import reader
from papac_net.wire import contract as c
from papac_net.wire.session import add_zenoh_args, session_from_args

log = logging.getLogger("papac.replay")


def retable(key: str, table: str) -> str:
    """``key`` (``papac/<t>/...``) on ``table`` instead."""
    parts = key.split("/")
    if len(parts) < 3 or parts[0] != c.ROOT:
        raise ValueError(f"not a papac key: {key!r}")
    parts[1] = c.validate_id(table, "table")
    return "/".join(parts)


def plan(messages: Iterable[tuple[Channel, Message]], table: str, speed: float = 1.0) -> list[tuple[float, str, bytes]]:
    """``(offset s, key on table, payload)`` for every replayable message, in log-time
    order (file order breaks ties); offsets from the first message, divided by ``speed``."""
    if not speed > 0:
        raise ValueError(f"speed must be > 0, got {speed!r}")
    picked = [
        (m.log_time, i, ch.topic, m.data)
        for i, (ch, m) in enumerate(messages)
        if ch.message_encoding == "msgpack" and ch.topic.startswith(c.ROOT + "/")
    ]
    picked.sort()
    if not picked:
        return []
    t0 = picked[0][0]
    return [((t - t0) / 1e9 / speed, retable(topic, table), data) for t, _, topic, data in picked]


def add_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", type=input_file, help="an MCAP file written by papac record")
    add_zenoh_args(p)
    p.add_argument(
        "--speed", type=float_in(0, 1000, lo_open=True), default=1.0, help="time scale: 2 replays twice as fast (> 0)"
    )
    p.add_argument(
        "--delay", type=float_in(0, 60), default=1.0, help="wait this long for peers to link before the first put (s)"
    )
    p.add_argument("-v", "--verbose", action="store_true", help="log at debug level")


def run(args: argparse.Namespace) -> int:
    setup_logging(args.verbose)
    if not args.file.is_file():
        raise SystemExit(f"error: {args.file}: no such file")
    rec = reader.read(args.file)
    if rec.truncated:
        log.warning("%s is cut short (%s): replaying its %d complete messages", args.file, rec.error, len(rec.messages))
    steps = plan(rec.messages, args.table, args.speed)
    stopping = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, frame: stopping.set())
    session = session_from_args(args)
    pubs = {}
    late: list[float] = []
    sent = 0
    try:
        stopping.wait(args.delay)
        t0 = time.monotonic()
        for offset, key, data in steps:
            if stopping.is_set():
                break
            dt = t0 + offset - time.monotonic()
            if dt > 0:
                stopping.wait(dt)
            else:
                late.append(-dt)
            pub = pubs.get(key)
            if pub is None:
                pub = pubs[key] = session.declare_publisher(key)
            pub.put(data)
            sent += 1
        time.sleep(0.2)  # let the last puts leave before the session goes
    finally:
        for pub in pubs.values():
            pub.undeclare()
        session.close()
    late.sort()
    p99 = late[int(0.99 * (len(late) - 1))] * 1e3 if late else 0.0
    print(
        json.dumps(
            {
                "messages": sent,
                "of": len(steps),
                "keys": len(pubs),
                "duration_s": round(steps[-1][0], 3) if steps else 0.0,
                "late_p99_ms": round(p99, 3),
            }
        ),
        flush=True,
    )
    return 0 if sent == len(steps) else 1
