"""Layouts are data end to end: the number of targets comes from the layout file.

The wire bounds a target index only loosely (:data:`papac_net.wire.contract.MAX_TARGETS`);
the task publishes indices below its layout's count and every consumer refuses (and
counts) an index outside the layout it loaded.
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
import threading
import time
from collections import Counter
from pathlib import Path

import pytest
from netutil import records, wait_for

from papac_net.config import ConfigError
from papac_net.task import load_task_config
from papac_net.task.table import session_plan
from papac_net.wire import contract as c
from papac_net.wire.codec import WireError, decode, encode

COLOURS = ("red", "orange", "yellow", "green", "cyan", "blue", "purple")


def write_layout(path: Path, n: int, width: float = 0.836) -> Path:
    """The shipped layout with ``n`` targets evenly spaced across y (centred in n equal strips)."""
    text = (Path(c.__file__).parent.parent / "data" / "layout.toml").read_text()
    ys = [round(width * (i + 0.5) / n, 4) for i in range(n)]
    colours = [COLOURS[i % len(COLOURS)] for i in range(n)]
    out = []
    for line in text.splitlines():
        if line.startswith("target_y ="):
            line = f"target_y = {json.dumps(ys)}"
        elif line.startswith("target_colours ="):
            line = f"target_colours = {json.dumps(colours)}"
        out.append(line)
    path.write_text("\n".join(out) + "\n")
    return path


def test_the_layout_sets_the_target_count(tmp_path):
    lay = load_task_config(write_layout(tmp_path / "seven.toml", 7)).layout
    assert lay.n_targets == 7 and lay.target(6) == (lay.target_x, lay.target_y[6])
    with pytest.raises(IndexError, match="outside"):
        lay.target(7)


def test_a_layout_beyond_the_wire_bound_is_refused_by_name(tmp_path):
    with pytest.raises(ConfigError, match="target_y"):
        load_task_config(write_layout(tmp_path / "many.toml", c.MAX_TARGETS + 1))
    assert load_task_config(write_layout(tmp_path / "max.toml", c.MAX_TARGETS)).layout.n_targets == c.MAX_TARGETS


@pytest.mark.parametrize("n", [1, 3, 5, 7, 12])
def test_the_session_plan_balances_the_layouts_targets_per_block_and_per_session(tmp_path, n):
    cfg = load_task_config(write_layout(tmp_path / f"l{n}.toml", n))
    for blocks in (1, 2, 3):
        proto = dataclasses.replace(cfg.protocol, blocks=blocks)
        for trials in range(1, 3 * n + 2):
            plan = session_plan(cfg.layout, proto, trials=trials, seed=trials)
            assert {t for _, t in plan.schedule} <= set(range(n))
            groups = [plan.schedule] + [[s for s in plan.schedule if s[0] == b] for b in range(blocks)]
            for group in groups:  # the session, then each block: no target more than once ahead
                counts = Counter(t for _, t in group)
                spread = [counts.get(t, 0) for t in range(n)]
                assert max(spread) - min(spread) <= 1, (blocks, trials, spread)


def _state(index: int) -> bytes:
    return encode(
        c.Kind.TASK_STATE,
        seq=0,
        trial=0,
        block=0,
        phase="free",
        disc={"p": [-0.6, 0.4, 0.0], "holder": None, "passed_by": None},
        target={"index": index, "p": [0.6, 0.4]},
        sides={"papac": "A", "human": "B"},
        trials_completed=0,
        trials_total=10,
        received=False,
    )


def test_the_wire_carries_any_index_below_the_sanity_bound():
    assert decode(c.Kind.TASK_STATE, _state(c.MAX_TARGETS - 1)).target.index == c.MAX_TARGETS - 1
    with pytest.raises(WireError, match="target.index"):
        decode(c.Kind.TASK_STATE, _state(c.MAX_TARGETS))


def test_the_agent_refuses_and_counts_a_target_outside_its_layout(procs, sessions):
    """An agent on the shipped 5-target layout is sent a state naming target 6."""
    procs.start("agent", "agent", "--seed", "1", listen=True)
    s = sessions(connect=[procs.endpoint])
    pub = s.declare_publisher(c.task_state_key(procs.table))
    rejected: dict[str, int] = {}

    def on_agent_state(sample) -> None:
        msg = decode(c.Kind.AGENT_STATE, bytes(sample.payload.to_bytes()))
        rejected.update(dict(msg.rejected))

    sub = s.declare_subscriber(c.agent_state_key(procs.table, "papac"), on_agent_state)
    key = c.task_state_key(procs.table)

    def sent_and_counted() -> bool:
        pub.put(_state(6))
        time.sleep(0.1)
        return rejected.get(key, 0) >= 1

    assert wait_for(sent_and_counted, 30), procs.log("agent")
    assert procs.alive("agent"), procs.log("agent")
    assert "outside this layout" in procs.log("agent")
    sub.undeclare()


def test_a_seven_target_demo_runs_end_to_end(tmp_path, watch):
    layout = write_layout(tmp_path / "seven.toml", 7)
    run = tmp_path / "run"
    watch.add_dir(run)
    out = subprocess.run(
        [sys.executable, "-m", "papac_net.cli", "demo", "--trials", "7", "--layout", str(layout), "--json"]
        + ["--out", str(run), "--timeout", "300"],
        capture_output=True,
        text=True,
        timeout=360,
    )
    watch.add_text("demo", out.stdout + out.stderr)
    assert out.returncode == 0, out.stderr[-3000:] + out.stdout[-2000:]
    assert "died" not in out.stderr, out.stderr[-3000:]
    s = json.loads(out.stdout.strip().splitlines()[-1])
    assert s["trials_requested"] == 7 and s["trials_completed"] == 7, s
    assert s["restarts"] == {"task": 0, "agent": 0, "tracker": 0}
    rs = records(run / "trials.jsonl")
    assert len(rs) == 7 and all(r["completed"] for r in rs)
    assert sorted(r["target"] for r in rs) == list(range(7)), [r["target"] for r in rs]


def test_osc_out_sends_only_targets_of_its_layout(procs, sessions, tmp_path):
    """osc-out on a 3-target layout: a state naming target 4 is refused and counted, target 2 sent."""
    from pythonosc.dispatcher import Dispatcher
    from pythonosc.osc_server import ThreadingOSCUDPServer

    got: list[tuple] = []
    disp = Dispatcher()
    disp.map("/papac/target", lambda address, *args: got.append(args))
    server = ThreadingOSCUDPServer(("127.0.0.1", 0), disp)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        layout = write_layout(tmp_path / "three.toml", 3)
        port = str(server.server_address[1])
        procs.start("osc-out", "osc-out", "--port", port, "--layout", str(layout), "--fps", "50", listen=True)
        s = sessions(connect=[procs.endpoint])
        pub = s.declare_publisher(c.task_state_key(procs.table))
        status: dict[str, int] = {}

        def on_status(sample) -> None:
            msg = decode(c.Kind.NODE_STATUS, bytes(sample.payload.to_bytes()))
            status.update(dict(msg.rejected))

        s.declare_subscriber(c.node_status_key(procs.table, "viewer", "osc-out"), on_status)
        key = c.task_state_key(procs.table)

        def refused() -> bool:
            pub.put(_state(4))
            time.sleep(0.1)
            return status.get(key, 0) >= 1

        assert wait_for(refused, 30), procs.log("osc-out")
        assert got == [], got
        assert wait_for(lambda: pub.put(_state(2)) or got, 10), procs.log("osc-out")
        assert {a[0] for a in got} == {2}
        assert procs.alive("osc-out") and "outside this layout" in procs.log("osc-out")
    finally:
        server.shutdown()
        server.server_close()


def test_per_target_figures_follow_the_layout(tmp_path):
    from papac_net import figures
    from papac_net.task.record import TrialRecord

    seven = load_task_config(write_layout(tmp_path / "seven.toml", 7)).layout
    recs = [
        TrialRecord(t, 0, t, 0.4, {"papac": "A", "human": "B"}, 0.0, first_picker="papac" if t % 2 else "human")
        for t in range(7)
    ]
    recs[3].passes.append((1.0, "papac", 0.0, 0.4))
    fig = figures.fig_targets(recs, seven, "papac")
    ax = fig.axes[0]
    assert [t.get_text() for t in ax.get_xticklabels()] == [f"{i}\n{c}" for i, c in enumerate(COLOURS)]
    heights = {round(b.get_x() + b.get_width() / 2): b.get_height() for b in ax.patches if b.get_height() > 0}
    assert heights == {3: 100.0}  # target 3's one trial, picked first by papac, was passed
    five = load_task_config().layout
    with pytest.raises(ValueError, match="trial 5 has target 5, but the layout has 5 targets"):
        figures.fig_targets(recs, five, "papac")
    odd = dataclasses.replace(seven, target_colours=("red", "no-such-colour", *COLOURS[2:]))
    figures.fig_paths(recs, odd)  # an unknown colour name is drawn grey, not an error
