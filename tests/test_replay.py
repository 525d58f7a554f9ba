"""``papac replay``: a recording's papac keys back on the network, on another table,
with their original spacing scaled by ``--speed``."""

from __future__ import annotations

import json
import statistics
import time

import pytest
from netutil import wait_for

from papac_net.record import reader
from papac_net.record.recorder import Recorder
from papac_net.record.replay import plan, retable
from papac_net.task import load_task_config
from papac_net.wire import contract as c
from papac_net.wire.codec import decode, encode

SPACING_NS = 20_000_000


def _recording(path, n=60):
    """``n`` hand samples 20 ms apart and a task event on table ``orig``, plus what the
    recorder adds itself (scene, liveliness)."""
    rec = Recorder(path, load_task_config(None).layout, "orig")
    t0 = time.time_ns()
    payloads = []
    rec.liveliness(c.alive_key("orig", "tracker", "human"), True, t0)
    for i in range(n):
        data = encode("tracker_hand", seq=i, p=[0.01 * i, 0.2, 0.0])
        payloads.append((c.tracker_hand_key("orig", "human"), data))
        rec.sample(payloads[-1][0], data, t0 + i * SPACING_NS)
        if i == n // 2:
            ev = encode("task_events", seq=0, kind="pick", trial=0, actor="human", p=[0.1, 0.2, 0.0])
            payloads.append((c.task_events_key("orig"), ev))
            rec.sample(payloads[-1][0], ev, t0 + i * SPACING_NS + 1)
        rec.scene(t0 + i * SPACING_NS)
    rec.close()
    return payloads


def test_plan_keeps_papac_keys_in_log_time_order_rewrites_the_table_and_scales_time(tmp_path):
    path = tmp_path / "r.mcap"
    payloads = _recording(path, n=10)
    steps = plan(reader.read(path).messages, "t2", speed=2.0)
    assert [(k, d) for _, k, d in steps] == [(retable(k, "t2"), d) for k, d in payloads]
    assert all(k.startswith("papac/t2/") for _, k, _ in steps)
    assert steps[1][0] == pytest.approx(SPACING_NS / 2e9)
    with pytest.raises(ValueError):
        plan([], "t2", speed=0)
    with pytest.raises(ValueError):
        retable("papac/t1/x", "bad/table")


def test_replay_republishes_the_same_payloads_in_order_with_the_original_spacing(procs, sessions, tmp_path):
    path = tmp_path / "r.mcap"
    payloads = _recording(path)
    got: list[tuple[str, bytes, float]] = []
    s = sessions(listen=[procs.endpoint], connect=[])
    s.declare_subscriber(
        f"papac/{procs.table}/**", lambda smp: got.append((str(smp.key_expr), smp.payload.to_bytes(), time.monotonic()))
    )
    p = procs.start("replay", "replay", str(path), "--speed", "2")
    assert p.wait(60) == 0, procs.log("replay")
    out = json.loads(procs.log("replay").strip().splitlines()[-1])
    assert out["messages"] == len(payloads) and out["keys"] == 2
    assert wait_for(lambda: len(got) == len(payloads), 10), len(got)
    assert [(k, d) for k, d, _ in got] == [(retable(k, procs.table), d) for k, d in payloads]
    decode("tracker_hand", got[0][1])
    hand = [t for k, _, t in got if k.endswith("/hand")]
    gaps = [b - a for a, b in zip(hand, hand[1:], strict=False)]
    # 20 ms recorded, replayed twice as fast: 10 ms apart (a loaded machine may jitter).
    assert statistics.median(gaps) == pytest.approx(0.010, rel=0.5)
    assert hand[-1] - hand[0] == pytest.approx(59 * 0.010, rel=0.3)
