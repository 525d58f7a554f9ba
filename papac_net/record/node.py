"""``papac record``: every key of one table into an MCAP file (docs/recording.md).

A plain Zenoh peer (no role, no liveliness token: it only listens) subscribed to
``papac/<table>/**`` and to the table's liveliness tokens.  Samples wait in Zenoh's own
FIFO (no Python, so no GIL, on Zenoh's receive path: a busy writer never makes a
publisher drop); a reader thread stamps each with its receive time and queues it; the
main thread writes the file, draws the scene at ``--scene-rate`` and ends a chunk every
``--flush`` seconds.  On SIGINT/SIGTERM (or
after ``--duration``) it closes the file and prints its summary as one JSON line, also
when the Zenoh session does not close in time (it then leaves without it).
"""

from __future__ import annotations

import argparse
import collections
import json
import logging
import os
import signal
import threading
import time
from typing import Any

import zenoh

from papac_net.argtypes import float_in, input_file, output_file
from papac_net.nodes.node import CLOSE_TIMEOUT_S, returns_within, setup_logging
from papac_net.record.recorder import Recorder
from papac_net.task import load_task_config
from papac_net.wire import contract as c
from papac_net.wire.session import add_zenoh_args, session_from_args

log = logging.getLogger("papac.record")

#: Samples Zenoh holds for the reader thread; when full, Zenoh's receive path waits
#: (back-pressure to the publishers) rather than dropping.
FIFO_SAMPLES = 1 << 16


def add_args(p: argparse.ArgumentParser) -> None:
    add_zenoh_args(p)
    p.add_argument("--out", type=output_file, required=True, help="the MCAP file to write (replaced if it exists)")
    p.add_argument(
        "--layout", type=input_file, default=None, help="layout TOML for the scene (default: the shipped one)"
    )
    p.add_argument(
        "--duration", type=float_in(0), default=0.0, help="stop after this many seconds (0: until signalled)"
    )
    p.add_argument(
        "--scene-rate",
        type=float_in(0, 1000, lo_open=True),
        default=30.0,
        help="Foxglove scene updates at most this often (Hz)",
    )
    p.add_argument(
        "--flush", type=float_in(0, 1, lo_open=True), default=0.5, help="end a chunk and flush at least this often (s)"
    )
    p.add_argument("-v", "--verbose", action="store_true", help="log at debug level")


def run(args: argparse.Namespace) -> int:
    setup_logging(args.verbose)
    if args.scene_rate <= 0:
        raise SystemExit("error: --scene-rate must be > 0 Hz")
    layout = load_task_config(args.layout).layout
    stopping = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, frame: stopping.set())
    args.out.parent.mkdir(parents=True, exist_ok=True)
    rec = Recorder(args.out, layout, args.table)
    # deque.append is atomic: the zenoh threads never wait for the file.
    inbox: collections.deque[tuple[int, str, bytes, int]] = collections.deque()
    SAMPLE, LIVE = 0, 1

    def on_live(s: Any) -> None:
        inbox.append((LIVE, str(s.key_expr), b"" if s.kind == zenoh.SampleKind.DELETE else b"1", time.time_ns()))

    session = session_from_args(args)
    sub = session.declare_subscriber(c.table_keys(args.table), zenoh.handlers.FifoChannel(FIFO_SAMPLES))
    live = session.liveliness().declare_subscriber(f"{c.ROOT}/{args.table}/alive/**", on_live, history=True)

    def read() -> None:
        put = zenoh.SampleKind.PUT
        try:
            while True:
                s = sub.recv()
                if s.kind == put:
                    inbox.append((SAMPLE, str(s.key_expr), s.payload.to_bytes(), time.time_ns()))
        except zenoh.ZError:  # the session closed and the FIFO is empty: done
            pass

    reader = threading.Thread(target=read, name="record-reader", daemon=True)
    reader.start()
    log.info("recording %s to %s", c.table_keys(args.table), args.out)
    scene_period, flush_period = 1.0 / args.scene_rate, args.flush
    t0 = time.monotonic()
    next_scene = next_flush = t0
    pop = inbox.popleft

    def drain() -> None:
        while inbox:
            what, key, data, t_ns = pop()
            if what == SAMPLE:
                rec.sample(key, data, t_ns)
            else:
                rec.liveliness(key, bool(data), t_ns)

    try:
        while not stopping.is_set():
            drain()
            now = time.monotonic()
            if now >= next_scene:
                next_scene = now + scene_period
                rec.scene(time.time_ns())
            if now >= next_flush:
                next_flush = now + flush_period
                rec.flush()
            if args.duration and now - t0 >= args.duration:
                break
            stopping.wait(0.005)
    finally:

        def shut() -> None:
            try:
                live.undeclare()
            except Exception:  # gone with the session already: nothing to release
                pass
            # Closing the session ends the reader's recv once the FIFO is empty
            # (undeclaring the subscriber under a blocked recv is refused).
            session.close()

        # Each step of the way out is logged: a recorder once sat over 30 s after SIGTERM with
        # nothing in its log to say where.
        log.info("stopping: closing the session")
        # A close that hangs (as a node's can, CLOSE_TIMEOUT_S) must not keep the file open.
        closed = returns_within(shut, CLOSE_TIMEOUT_S)
        if closed:
            reader.join(5)
        else:
            log.error("the zenoh session did not close within %.0f s: closing the file without it", CLOSE_TIMEOUT_S)
        drain()  # what arrived before the subscribers went
        summ = rec.close()
        log.info("closed %s", args.out)
    print(json.dumps(summ), flush=True)
    if not closed:  # the session's threads would keep the process alive
        logging.shutdown()
        os._exit(0)
    return 0
