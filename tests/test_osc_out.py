"""``papac osc-out`` feeds a VR engine: python-osc's own server receives PAPAc's hand, the
disc, the target, the trial and the events of a real session, in the table frame."""

from __future__ import annotations

import math
import threading
import time

import msgpack
from netutil import records, wait_for
from pythonosc.dispatcher import Dispatcher
from pythonosc.osc_server import ThreadingOSCUDPServer

from papac_net.wire import contract as c


def test_a_vr_engine_gets_the_table_over_osc(procs, sessions, tmp_path):
    got: dict[str, list[tuple[float, tuple]]] = {}
    lock = threading.Lock()

    def on_any(address: str, *args: object) -> None:
        with lock:
            got.setdefault(address, []).append((time.monotonic(), args))

    disp = Dispatcher()
    disp.set_default_handler(on_any)
    server = ThreadingOSCUDPServer(("127.0.0.1", 0), disp)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        rec = tmp_path / "trials.jsonl"
        procs.start("task", "task", "--trials", "2", "--seed", "3", "--records", str(rec), listen=True)
        procs.start("agent", "agent", "--seed", "4")
        procs.start("tracker", "tracker-bridge", "--source", "sim", "--seed", "5")
        procs.start("osc-out", "osc-out", "--port", str(server.server_address[1]), "--fps", "90")
        s = sessions(connect=[procs.endpoint])
        states: list[dict] = []
        s.declare_subscriber(
            c.task_state_key(procs.table), lambda smp: states.append(msgpack.unpackb(smp.payload.to_bytes()))
        )
        assert wait_for(lambda: len(records(rec)) >= 2, 90), procs.log("task")[-2000:]
        with lock:
            snap = {k: list(v) for k, v in got.items()}
    finally:
        server.shutdown()
        server.server_close()
    hands = snap.get("/papac/papac/hand", [])
    assert len(hands) > 100, sorted(snap)
    span = hands[-1][0] - hands[0][0]
    assert len(hands) / span > 45, f"{len(hands)} hands in {span:.1f} s"  # 90 Hz asked; half is plenty
    assert all(len(a) == 3 and all(isinstance(x, float) and abs(x) < 2 for x in a) for _, a in hands)
    # The disc and target where the task says they are (free discs do not move).
    free = [st for st in states if st["phase"] == "free" and st["disc"] is not None]
    assert free
    discs = {tuple(round(x, 3) for x in a[:3]) for _, a in snap["/papac/disc"]}
    assert any(math.dist(st["disc"]["p"], d) < 0.002 for st in free for d in discs), (
        "no OSC disc position matches a task state"
    )
    targets = {(a[0], round(a[1], 3), round(a[2], 3)) for _, a in snap["/papac/target"]}
    assert any(
        (st["target"]["index"], round(st["target"]["p"][0], 3), round(st["target"]["p"][1], 3)) in targets
        for st in free
    )
    phases = {a[2] for _, a in snap["/papac/trial"]}
    assert {"free", "held"} <= phases, phases
    kinds = [a[0] for _, a in snap.get("/papac/event", [])]
    assert "trial_start" in kinds and "pick" in kinds and "complete" in kinds, kinds
