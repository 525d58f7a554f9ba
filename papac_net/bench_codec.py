"""``papac bench codec``: the cost of decoding (parsing and validating) and encoding one
payload of each kind, against a parse-only baseline (``msgpack.unpackb`` of the same
bytes) timed in the same process.

The payloads are typical ones (a tracker sample with and without velocity, a task state
with a held disc, a bridge state with a keep-out zone, ...).  Each figure is the median
and p99 over batches of calls (ns per call); the ratio is decode against the baseline.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import msgpack
import numpy as np

from papac_net.wire.codec import decode, encode
from papac_net.wire.contract import Kind

#: (label, kind, body without the header): what the nodes send, sized as in a session.
EXAMPLES: tuple[tuple[str, Kind, dict[str, Any]], ...] = (
    ("tracker_hand (p)", Kind.TRACKER_HAND, {"p": [0.31, 0.62, 0.03]}),
    ("tracker_hand (p, vel)", Kind.TRACKER_HAND, {"p": [0.31, 0.62, 0.03], "vel": [-0.4, 0.2, 0.0]}),
    ("agent_setpoint", Kind.AGENT_SETPOINT, {"p": [0.3, 0.2, 0.03], "vel": [0.5, 0.1, 0.0], "src_seq": 4411}),
    ("hand_actual", Kind.HAND_ACTUAL, {"p": [0.3, 0.2, 0.03], "vel": [0.5, 0.1, 0.0]}),
    ("bridge_command", Kind.BRIDGE_COMMAND, {"p": [0.3, 0.2, 0.03], "vel": [0.5, 0.1, 0.0], "acc": [1.0, 0.0, 0.0]}),
    (
        "task_state (held)",
        Kind.TASK_STATE,
        {
            "trial": 41,
            "block": 0,
            "phase": "held",
            "disc": {"p": [-0.2, 0.4, 0.03], "holder": "papac", "passed_by": None},
            "target": {"index": 2, "p": [0.6, 0.418]},
            "sides": {"papac": "A", "human": "B"},
            "trials_completed": 41,
            "trials_total": 300,
            "received": False,
            "hands": {"papac": [-0.2, 0.4, 0.03], "human": [0.3, 0.7, 0.0]},
        },
    ),
    (
        "bridge_state (keep_out)",
        Kind.BRIDGE_STATE,
        {
            "mode": "tracking",
            "separation_m": 0.42,
            "s_p_m": 0.21,
            "v_scale": 1.0,
            "counters": {"protective_stops": 0, "watchdog_stops": 0, "rejected_jump": 0},
            "held": False,
            "keep_out": {"centre": [-0.14, 0.26], "radius": 0.17, "tail": [0.0, -1.0]},
        },
    ),
)


def _time(fn: Callable[[], object], batches: int, batch: int) -> np.ndarray:
    clock = time.perf_counter_ns
    out = np.empty(batches)
    for i in range(batches):
        t0 = clock()
        for _ in range(batch):
            fn()
        out[i] = (clock() - t0) / batch
    return out


def _figures(ns: np.ndarray) -> dict[str, float]:
    return {"p50_ns": round(float(np.median(ns)), 1), "p99_ns": round(float(np.percentile(ns, 99)), 1)}


def bench_codec(batches: int = 400, batch: int = 250) -> dict[str, object]:
    """Decode, encode and parse-only figures (ns per call) for every example payload."""
    unpack = msgpack.unpackb
    rows = []
    for label, kind, body in EXAMPLES:
        data = encode(kind, seq=12345, t=time.time(), **body)

        def dec(kind: Kind = kind, data: bytes = data) -> object:
            return decode(kind, data)

        def base(data: bytes = data) -> object:
            return unpack(data, raw=False, strict_map_key=False)

        def enc(kind: Kind = kind, body: dict[str, Any] = body) -> object:
            return encode(kind, seq=12345, **body)

        _time(dec, 20, batch)  # warm-up
        d, b, e = _time(dec, batches, batch), _time(base, batches, batch), _time(enc, batches // 4, batch)
        rows.append(
            {
                "payload": label,
                "bytes": len(data),
                "decode": _figures(d),
                "encode": _figures(e),
                "baseline_unpackb": _figures(b),
                "decode_to_unpackb_p50": round(float(np.median(d) / np.median(b)), 2),
            }
        )
    return {"bench": "codec", "unit": "ns per call", "calls_per_figure": batches * batch, "payloads": rows}
