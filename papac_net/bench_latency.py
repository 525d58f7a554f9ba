"""``papac bench latency``: tracker sample published -> the setpoint computed from it
received, across processes on loopback Zenoh, against a raw UDP echo between the same
two processes in the same run (the floor).

This process plays the tracker (it holds the tracker's liveliness token and publishes
``tracker/<actor>/hand`` samples) and listens for ``agent/<id>/setpoint``; the agent runs
as its own process with ``--trigger sample`` and echoes UDP on a loopback port.  Each
setpoint carries ``src_seq``, the seq of the sample it was computed from, so a sample's
latency is the time from its ``put`` to the arrival of the first setpoint naming it.
Both paths are round trips between the same two processes.  A third figure, a raw
Zenoh echo (a subscriber that republishes the bytes it gets, no decoding, no model) in a
separate process, shows how much of the latency is the transport's own: it is measured
in the same run, on keys outside the ``papac/`` contract (``bench/<table>/ping|pong``).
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
from papac_net.wire.codec import Outbox, decode
from papac_net.wire.session import open_session


def _free(kind: int) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _figures(ms: list[float]) -> dict[str, float]:
    return {"p50_ms": round(statistics.median(ms), 4), "p99_ms": round(float(np.percentile(ms, 99)), 4),
            "max_ms": round(max(ms), 4), "n": len(ms)}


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
            except socket.timeout:
                continue
            out.append((time.perf_counter() - t0) * 1e3)
            time.sleep(max(0.0, period - (time.perf_counter() - t0)))
    return out


def raw_echo(endpoint: str, table: str) -> None:
    """Republish every ``bench/<table>/ping`` payload on ``bench/<table>/pong``."""
    s = open_session(connect=[endpoint], listen=["tcp/127.0.0.1:0"])
    pub = s.declare_publisher(f"bench/{table}/pong")
    s.declare_subscriber(f"bench/{table}/ping", lambda smp: pub.put(smp.payload))
    stop = threading.Event()
    import signal
    signal.signal(signal.SIGTERM, lambda *a: stop.set())
    stop.wait(600)
    s.close()


def zenoh_rtts(session, endpoint: str, table: str, n: int, period: float) -> list[float]:
    echo = subprocess.Popen([sys.executable, "-m", "papac_net.bench_latency", "--echo", endpoint, table],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, stdin=subprocess.DEVNULL)
    got: dict[bytes, float] = {}
    ev = threading.Event()

    def cb(smp) -> None:
        got[bytes(smp.payload.to_bytes())] = time.perf_counter()
        ev.set()
    sub = session.declare_subscriber(f"bench/{table}/pong", cb)
    pub = session.declare_publisher(f"bench/{table}/ping")
    out: list[float] = []
    try:
        deadline = time.monotonic() + 30
        while not got and time.monotonic() < deadline:
            pub.put(b"hello")
            time.sleep(0.05)
        for i in range(n):
            k = i.to_bytes(8, "little")
            ev.clear()
            t0 = time.perf_counter()
            pub.put(k)
            ev.wait(0.2)
            if k in got:
                out.append((got[k] - t0) * 1e3)
            time.sleep(max(0.0, period - (time.perf_counter() - t0)))
    finally:
        sub.undeclare()
        echo.terminate()
        echo.wait(5)
    return out


def bench_latency(samples: int = 6000, rate_hz: float = 500.0, table: str = "bench") -> dict[str, object]:
    port, udp_port = _free(socket.SOCK_STREAM), _free(socket.SOCK_DGRAM)
    endpoint = f"tcp/127.0.0.1:{port}"
    session = open_session(listen=[endpoint])
    agent = subprocess.Popen([sys.executable, "-m", "papac_net.cli", "agent", "--table", table, "--connect", endpoint,
                              "--listen", "tcp/127.0.0.1:0", "--trigger", "sample", "--udp-echo", str(udp_port)],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, stdin=subprocess.DEVNULL)
    sent: dict[int, float] = {}
    got: dict[int, float] = {}
    lock = threading.Lock()

    def on_setpoint(sample) -> None:
        t = time.perf_counter()
        try:
            seq = decode(c.Kind.AGENT_SETPOINT, sample.payload.to_bytes()).src_seq
        except Exception:
            return
        with lock:
            if seq >= 0 and seq not in got:
                got[seq] = t
    try:
        token = session.liveliness().declare_token(c.alive_key(table, "tracker", "human"))
        sub = session.declare_subscriber(c.agent_setpoint_key(table, "papac"), on_setpoint)
        pub = session.declare_publisher(c.tracker_hand_key(table, "human"))
        out = Outbox(c.Kind.TRACKER_HAND, pub.put)
        period = 1.0 / rate_hz
        # Warm up until the agent answers (session discovery, imports).
        deadline = time.monotonic() + 30
        while not got and time.monotonic() < deadline:
            out.send(p=[0.3, 0.6, 0.0], vel=[0.0, 0.0, 0.0])
            time.sleep(0.05)
        if not got:
            raise RuntimeError("the agent never answered")
        udp = udp_rtts(udp_port, samples, period)
        raw = zenoh_rtts(session, endpoint, table, samples, period)
        got.clear()
        t_next = time.perf_counter()
        for _ in range(samples):
            seq = out.next_seq
            t0 = time.perf_counter()
            out.send(p=[0.3, 0.6, 0.0], vel=[0.0, 0.0, 0.0])
            sent[seq] = t0
            t_next += period
            while time.perf_counter() < t_next:
                time.sleep(max(0.0, min(0.0005, t_next - time.perf_counter())))
        time.sleep(0.2)
        with lock:
            zl = [(got[s] - t0) * 1e3 for s, t0 in sent.items() if s in got]
        sub.undeclare()
        token.undeclare()
    finally:
        agent.terminate()
        try:
            agent.wait(5)
        except subprocess.TimeoutExpired:
            agent.kill()
        session.close()
    z, u, r = _figures(zl), _figures(udp), _figures(raw)
    return {"bench": "latency", "samples_sent": samples, "rate_hz": rate_hz,
            "zenoh_sample_to_setpoint": z, "udp_echo_floor": u, "zenoh_raw_echo": r,
            "answered_share": round(len(zl) / samples, 4),
            "ratio_p50": round(z["p50_ms"] / u["p50_ms"], 2), "ratio_p99": round(z["p99_ms"] / u["p99_ms"], 2),
            "ratio_p50_to_raw_zenoh": round(z["p50_ms"] / r["p50_ms"], 2),
            "goal": {"p50_ms": 0.3, "p99_ms": 1.0, "ratio": 3.0}}


if __name__ == "__main__":
    if len(sys.argv) == 4 and sys.argv[1] == "--echo":
        raw_echo(sys.argv[2], sys.argv[3])
    else:
        print(json.dumps(bench_latency()))
