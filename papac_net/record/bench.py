"""Benchmark of ``papac record``: the message rate it keeps up with and the CPU it costs.

``python -m papac_net.record.bench [--seconds S] [--scales 1,2,4]`` starts the recorder
as its own process and a publisher in another, which sends a session's traffic mix
(:data:`MIX`: the motion bridge's 1 kHz commands, its 250 Hz hand and 100 Hz state,
tracker and setpoints at 120 Hz, task state at 60 Hz, agent state at 30 Hz) times each
scale.  Per scale it prints, as one JSON line in all: messages sent and recorded per
second, lost (seq gaps), and the recorder's CPU seconds per wall second (from its
rusage).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from papac_net.supervisor import free_port
from papac_net.wire import contract as c

TABLE = "bench"

#: key maker, kind, body, rate (Hz) at scale 1.
MIX: tuple[tuple[str, str, dict[str, Any], float], ...] = (
    (
        c.bridge_command_key(TABLE, "papac"),
        "bridge_command",
        {"p": [0.3, 0.2, 0.0], "vel": [0.1] * 3, "acc": [0.0] * 3},
        1000,
    ),
    (c.hand_actual_key(TABLE, "papac"), "hand_actual", {"p": [0.3, 0.2, 0.0], "vel": [0.1, 0.0, 0.0]}, 250),
    (
        c.bridge_state_key(TABLE, "papac"),
        "bridge_state",
        {"mode": "tracking", "separation_m": 0.5, "s_p_m": 0.2, "v_scale": 1.0, "counters": {"stops": 0}},
        100,
    ),
    (c.tracker_hand_key(TABLE, "human"), "tracker_hand", {"p": [0.3, 0.6, 0.0]}, 120),
    (
        c.agent_setpoint_key(TABLE, "papac"),
        "agent_setpoint",
        {"p": [0.3, 0.2, 0.0], "vel": [0.0] * 3, "src_seq": 1},
        120,
    ),
    (
        c.task_state_key(TABLE),
        "task_state",
        {
            "trial": 3,
            "block": 0,
            "phase": "free",
            "disc": {"p": [-0.6, 0.4, 0.0], "holder": None, "passed_by": None},
            "target": {"index": 2, "p": [0.6, 0.418]},
            "sides": {"papac": "A", "human": "B"},
            "trials_completed": 3,
            "trials_total": 300,
            "hands": {"papac": [0.3, 0.2, 0.0], "human": [0.3, 0.6, 0.0]},
        },
        60,
    ),
    (
        c.agent_state_key(TABLE, "papac"),
        "agent_state",
        {
            "goal": "pickup",
            "x_s": -0.5,
            "x_p": -0.2,
            "alpha_s": 1.0,
            "alpha_p": -1.0,
            "coactor_present": True,
            "coactor_fresh": True,
            "rejected": {},
        },
        30,
    ),
)


def publish(endpoint: str, scale: float, seconds: float) -> None:
    """The publisher process: the mix times ``scale`` for ``seconds``; prints the count."""
    from papac_net.wire.codec import encode
    from papac_net.wire.session import open_session

    s = open_session(connect=[endpoint], listen=[])
    pubs = [(s.declare_publisher(key), kind, body, 1.0 / (rate * scale)) for key, kind, body, rate in MIX]
    time.sleep(1.0)  # let the link come up before the first put
    seqs = [0] * len(pubs)
    t0 = time.monotonic()
    due = [t0] * len(pubs)
    sent = 0
    while True:
        now = time.monotonic()
        if now - t0 >= seconds:
            break
        for i, (pub, kind, body, period) in enumerate(pubs):
            while due[i] <= now:
                pub.put(encode(kind, seq=seqs[i], **body))
                seqs[i] += 1
                due[i] += period
                sent += 1
        time.sleep(max(0.0, min(due) - time.monotonic()))
    print(json.dumps({"sent": sent, "seconds": round(time.monotonic() - t0, 3)}), flush=True)
    time.sleep(0.5)
    s.close()


def bench_record(seconds: float = 10.0, scales: tuple[float, ...] = (1.0, 2.0, 4.0)) -> dict[str, Any]:
    """Record the mix at each scale; the figures per scale (see the module docstring)."""
    out: dict[str, Any] = {"bench": "record", "seconds": seconds, "mix_hz": sum(m[3] for m in MIX), "runs": []}
    for scale in scales:
        with tempfile.TemporaryDirectory() as tmp:
            ep = f"tcp/127.0.0.1:{free_port()}"
            mcap = Path(tmp) / "bench.mcap"
            rec = subprocess.Popen(
                [sys.executable, "-m", "papac_net.cli", "record", "--table", TABLE, "--listen", ep, "--out", str(mcap)],
                stdout=subprocess.PIPE,
                stderr=subprocess.DEVNULL,
                text=True,
            )
            time.sleep(1.5)
            t_start = time.monotonic()
            pub = subprocess.run(
                [sys.executable, "-m", "papac_net.record.bench", "--publish", ep, str(scale), str(seconds)],
                capture_output=True,
                text=True,
                timeout=seconds + 60,
            )
            wall = time.monotonic() - t_start + 1.5
            rec.send_signal(signal.SIGTERM)
            _, status, usage = os.wait4(rec.pid, 0)
            rec.returncode = os.waitstatus_to_exitcode(status)
            summary = json.loads(rec.stdout.read().strip().splitlines()[-1])
            rec.stdout.close()
            sent = json.loads(pub.stdout.strip().splitlines()[-1])
            out["runs"].append(
                {
                    "scale": scale,
                    "offered_hz": round(sent["sent"] / sent["seconds"], 1),
                    "recorded_hz": round(summary["messages"] / sent["seconds"], 1),
                    "sent": sent["sent"],
                    "recorded": summary["messages"],
                    "lost": summary["lost"],
                    "cpu_s_per_s": round((usage.ru_utime + usage.ru_stime) / wall, 3),
                    "file_mb": round(mcap.stat().st_size / 1e6, 2),
                }
            )
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m papac_net.record.bench", description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="how long each scale publishes")
    ap.add_argument("--scales", default="1,2,4", help="comma-separated multiples of the mix's rates")
    ap.add_argument("--publish", nargs=3, metavar=("ENDPOINT", "SCALE", "SECONDS"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.publish:
        publish(args.publish[0], float(args.publish[1]), float(args.publish[2]))
        return 0
    print(json.dumps(bench_record(args.seconds, tuple(float(x) for x in args.scales.split(",")))))
    return 0


if __name__ == "__main__":
    sys.exit(main())
