"""Setpoint inter-arrival gaps under a whole ``papac demo``, seen by an observer session.

Runs ``papac demo ARGS`` (its children import what this interpreter imports), finds the
task's endpoint in its log, and joins the table with a Zenoh session of its own that
subscribes like the motion bridge does:

- ``agent/<id>/setpoint``: each sample's arrival (monotonic, this process) and its
  sender's ``t`` and ``seq``, so a gap is told apart as the agent's (it sent late) or the
  transport's and the receiver's (it was sent on time and arrived late);
- ``bridge/<id>/state``: the bridge's own ``watchdog_stops`` and ``relocations``
  counters, stamped when they change, so each watchdog stop the bridge counts is matched
  with the gap (or the side change) behind it.

Prints one JSON line: the gap statistics (ms: max, p99, p99.9, counts above 50 and 100
ms), the largest gaps with when they happened, and the watchdog onsets.  Usage::

    python tests/setpoint_gaps.py --driver sim-arm --trials 30 --seed 8 --json
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from papac_net.wire import contract as c  # noqa: E402
from papac_net.wire.codec import WireError, decode  # noqa: E402
from papac_net.wire.session import open_session  # noqa: E402

LISTEN = re.compile(r"listen \['tcp/127\.0\.0\.1:(\d+)'\]")


def gap_stats(gaps_s: list[float] | np.ndarray) -> dict[str, float | int]:
    """Max, p99, p99.9 (ms) and counts above 50 and 100 ms of inter-arrival gaps (s)."""
    g = np.asarray(gaps_s, dtype=float) * 1e3
    if g.size == 0:
        return {"n": 0}
    return {
        "n": int(g.size),
        "median_ms": round(float(np.median(g)), 2),
        "p99_ms": round(float(np.percentile(g, 99)), 2),
        "p99_9_ms": round(float(np.percentile(g, 99.9)), 2),
        "max_ms": round(float(g.max()), 2),
        "over_50ms": int((g > 50).sum()),
        "over_100ms": int((g > 100).sum()),
    }


class Observer:
    """The subscriptions: setpoint arrivals, the bridge's counters."""

    def __init__(self, table: str, port: int, agent: str = "papac") -> None:
        self.lock = threading.Lock()
        self.arrival: list[float] = []
        self.sent: list[float] = []
        self.seq: list[int] = []
        self.onsets: list[dict] = []  # changes of watchdog_stops / relocations / protective_stops
        self._last: dict[str, int] = {}
        self.t0 = time.monotonic()
        self.session = open_session(connect=[f"tcp/127.0.0.1:{port}"], listen=["tcp/127.0.0.1:0"])

        def on_setpoint(sample) -> None:
            now = time.monotonic()
            try:
                m = decode(c.Kind.AGENT_SETPOINT, sample.payload.to_bytes())
            except WireError:
                return
            with self.lock:
                self.arrival.append(now)
                self.sent.append(m.t)
                self.seq.append(m.seq)

        def on_bridge(sample) -> None:
            now = time.monotonic()
            try:
                m = decode(c.Kind.BRIDGE_STATE, sample.payload.to_bytes())
            except WireError:
                return
            with self.lock:
                for k in ("watchdog_stops", "relocations", "protective_stops"):
                    v = m.counters.get(k, 0)
                    if k in self._last and v != self._last[k]:
                        self.onsets.append({"counter": k, "value": v, "at_s": round(now - self.t0, 3)})
                    self._last[k] = v

        self.subs = [
            self.session.declare_subscriber(c.agent_setpoint_key(table, agent), on_setpoint),
            self.session.declare_subscriber(c.bridge_state_key(table, agent), on_bridge),
        ]

    def close(self) -> None:
        for s in self.subs:
            s.undeclare()
        self.session.close()

    def report(self, top: int = 8) -> dict:
        with self.lock:
            arr, sent, seq = np.array(self.arrival), np.array(self.sent), np.array(self.seq)
            onsets = list(self.onsets)
        if arr.size < 2:
            return {"setpoints": int(arr.size), "onsets": onsets}
        gaps, sent_gaps = np.diff(arr), np.diff(sent)
        worst = np.argsort(gaps)[::-1][:top]
        return {
            "t0_monotonic": self.t0,  # at_s below counts from here (the task's path stamps share the clock)
            "setpoints": int(arr.size),
            "lost": int((np.diff(seq) - 1).clip(0).sum()),
            "arrival_gaps": gap_stats(gaps),
            "send_gaps": gap_stats(sent_gaps),
            "largest": [
                {
                    "at_s": round(float(arr[i] - self.t0), 3),
                    "arrival_gap_ms": round(float(gaps[i] * 1e3), 1),
                    "send_gap_ms": round(float(sent_gaps[i] * 1e3), 1),
                }
                for i in worst
            ],
            "onsets": onsets,
        }


def main(argv: list[str]) -> int:
    out = Path(tempfile.mkdtemp(prefix="gaps-"))
    if "--out" in argv:
        out = Path(argv[argv.index("--out") + 1])
    else:
        argv = [*argv, "--out", str(out)]
    table = argv[argv.index("--table") + 1] if "--table" in argv else "demo"
    demo = subprocess.Popen([sys.executable, "-m", "papac_net.cli", "demo", *argv], stdout=subprocess.PIPE, text=True)
    port = None
    deadline = time.monotonic() + 60
    while port is None and time.monotonic() < deadline and demo.poll() is None:
        log = out / "task.log"
        if log.exists():
            m = LISTEN.search(log.read_text(errors="replace"))
            port = int(m.group(1)) if m else None
        time.sleep(0.05)
    if port is None:
        demo.kill()
        print("no task endpoint found", file=sys.stderr)
        return 2
    obs = Observer(table, port)
    stdout, _ = demo.communicate()
    obs.close()
    summary = None
    for line in reversed(stdout.splitlines()):
        if line.startswith("{"):
            summary = json.loads(line)
            break
    print(json.dumps({"gaps": obs.report(), "demo": summary, "out": str(out)}))
    return demo.returncode


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
