"""``papac bench latency``: tracker sample published -> the setpoint computed from it
received, across processes on loopback Zenoh, against a raw UDP echo between the same
two processes in the same run (the floor).

This process plays the tracker (it holds the tracker's liveliness token and publishes
``tracker/<actor>/hand`` samples) and listens for ``agent/<id>/setpoint``; the agent runs
as its own process with ``--trigger sample`` and echoes UDP on a loopback port.  Each
setpoint carries ``src_seq``, the seq of the sample it was computed from, so a sample's
latency is the time from its ``put`` to the arrival of the first setpoint naming it.
Both paths are round trips between the same two processes.  The baseline is a raw
Zenoh echo (a subscriber that republishes the bytes it gets, no decoding, no model) in a
separate process, on keys outside the ``papac/`` contract (``bench/<table>/ping|pong``):
the transport's own round trip.  Agent and echo round trips are interleaved one for one
(alternating which goes first), so a busy moment of the machine costs both the same and
the ratio between them is what PAPAc adds.
"""

from __future__ import annotations

import json
import socket
import statistics
import subprocess
import sys
import threading
import time

import numpy as np

from papac_net.wire import contract as c
from papac_net.wire.codec import Outbox, WireError, decode
from papac_net.wire.session import open_session


def _free(kind: int) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _figures(ms: list[float]) -> dict[str, float]:
    return {
        "p50_ms": round(statistics.median(ms), 4),
        "p99_ms": round(float(np.percentile(ms, 99)), 4),
        "max_ms": round(max(ms), 4),
        "n": len(ms),
    }


def udp_rtts(port: int, n: int, period: float) -> list[float]:
    out = []
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.settimeout(0.5)
        for i in range(n):
            msg = i.to_bytes(8, "little")
            t0 = time.perf_counter()
            s.sendto(msg, ("127.0.0.1", port))
            try:
                while s.recv(64) != msg:
                    pass
            except TimeoutError:
                continue
            out.append((time.perf_counter() - t0) * 1e3)
            time.sleep(max(0.0, period - (time.perf_counter() - t0)))
    return out


def raw_echo(endpoint: str, table: str) -> None:
    """Republish every ``bench/<table>/ping`` payload on ``bench/<table>/pong``."""
    s = open_session(connect=[endpoint], listen=["tcp/127.0.0.1:0"])
    pub = s.declare_publisher(f"bench/{table}/pong", express=True)  # the QoS of the setpoint it stands for
    s.declare_subscriber(f"bench/{table}/ping", lambda smp: pub.put(smp.payload))
    stop = threading.Event()
    import signal

    signal.signal(signal.SIGTERM, lambda *a: stop.set())
    stop.wait(600)
    s.close()


class _Arrivals:
    """Arrival times (perf_counter s) by key, written by Zenoh's callback threads."""

    def __init__(self) -> None:
        self.at: dict[object, float] = {}
        self.event = threading.Event()

    def mark(self, key: object, t: float) -> None:
        self.at.setdefault(key, t)
        self.event.set()


def _spawn(*argv: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", *argv], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, stdin=subprocess.DEVNULL
    )


def _stop(p: subprocess.Popen) -> None:
    p.terminate()
    try:
        p.wait(5)
    except subprocess.TimeoutExpired:
        p.kill()
        p.wait()


def bench_latency(samples: int = 6000, rate_hz: float = 500.0, table: str = "bench") -> dict[str, object]:
    """Sample -> setpoint latency through a real ``papac agent``, interleaved one for one
    with a raw Zenoh echo (so both see the same machine load), and a UDP floor."""
    port, udp_port = _free(socket.SOCK_STREAM), _free(socket.SOCK_DGRAM)
    endpoint = f"tcp/127.0.0.1:{port}"
    session = open_session(listen=[endpoint])
    agent = _spawn(
        "papac_net.cli",
        "agent",
        "--table",
        table,
        "--connect",
        endpoint,
        "--listen",
        "tcp/127.0.0.1:0",
        "--trigger",
        "sample",
        "--udp-echo",
        str(udp_port),
    )
    echo = _spawn("papac_net.bench_latency", "--echo", endpoint, table)
    setpoints, pongs = _Arrivals(), _Arrivals()

    def on_setpoint(sample) -> None:
        t = time.perf_counter()
        try:
            seq = decode(c.Kind.AGENT_SETPOINT, sample.payload.to_bytes()).src_seq
        except WireError:
            return
        if seq >= 0:
            setpoints.mark(seq, t)

    def on_pong(sample) -> None:
        pongs.mark(bytes(sample.payload.to_bytes()), time.perf_counter())

    try:
        token = session.liveliness().declare_token(c.alive_key(table, "tracker", "human"))
        subs = [
            session.declare_subscriber(c.agent_setpoint_key(table, "papac"), on_setpoint),
            session.declare_subscriber(f"bench/{table}/pong", on_pong),
        ]
        hand = Outbox(c.Kind.TRACKER_HAND, session.declare_publisher(c.tracker_hand_key(table, "human")).put)
        ping = session.declare_publisher(f"bench/{table}/ping").put
        # Warm up until both answer (session discovery, imports).
        deadline = time.monotonic() + 30
        while not (setpoints.at and pongs.at) and time.monotonic() < deadline:
            hand.send(p=[0.3, 0.6, 0.0], vel=[0.0, 0.0, 0.0])
            ping(b"hello")
            time.sleep(0.05)
        if not (setpoints.at and pongs.at):
            raise RuntimeError("the agent or the echo never answered")
        udp = udp_rtts(udp_port, samples, 1.0 / rate_hz)
        setpoints.at.clear()
        pongs.at.clear()
        agent_ms, raw_ms = [], []
        period = 1.0 / rate_hz
        for i in range(samples):
            # One round trip each way per period, in alternating order.
            for which in (0, 1) if i % 2 == 0 else (1, 0):
                t_next = time.perf_counter() + period / 2
                if which == 0:
                    seq, arr = hand.next_seq, setpoints
                    arr.event.clear()
                    t0 = time.perf_counter()
                    hand.send(p=[0.3, 0.6, 0.0], vel=[0.0, 0.0, 0.0])
                    key, out = seq, agent_ms
                else:
                    key, arr, out = i.to_bytes(8, "little"), pongs, raw_ms
                    arr.event.clear()
                    t0 = time.perf_counter()
                    ping(key)
                deadline = t0 + 0.2
                # Other arrivals (the agent's periodic setpoints) set the event too.
                while key not in arr.at and (left := deadline - time.perf_counter()) > 0:
                    arr.event.wait(left)
                    arr.event.clear()
                if key in arr.at:
                    out.append((arr.at[key] - t0) * 1e3)
                while time.perf_counter() < t_next:
                    time.sleep(max(0.0, min(0.0005, t_next - time.perf_counter())))
        for sub in subs:
            sub.undeclare()
        token.undeclare()
    finally:
        _stop(echo)
        _stop(agent)
        session.close()
    z, u, r = _figures(agent_ms), _figures(udp), _figures(raw_ms)
    return {
        "bench": "latency",
        "samples_sent": samples,
        "rate_hz": rate_hz,
        "zenoh_sample_to_setpoint": z,
        "zenoh_raw_echo": r,
        "udp_echo_floor": u,
        "answered_share": round(len(agent_ms) / samples, 4),
        "ratio_to_raw_zenoh": {"p50": round(z["p50_ms"] / r["p50_ms"], 2), "p99": round(z["p99_ms"] / r["p99_ms"], 2)},
        "ratio_to_udp": {"p50": round(z["p50_ms"] / u["p50_ms"], 2), "p99": round(z["p99_ms"] / u["p99_ms"], 2)},
        "goal_ratio_to_raw_zenoh": 1.3,
    }


if __name__ == "__main__":
    if len(sys.argv) == 4 and sys.argv[1] == "--echo":
        raw_echo(sys.argv[2], sys.argv[3])
    else:
        print(json.dumps(bench_latency()))
