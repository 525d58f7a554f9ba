"""The networked loop: real Zenoh sessions on loopback, every node its own process."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import threading
import time

import msgpack
import zenoh
from netutil import absurd, free_udp_port, malformed, records, wait_for
from pythonosc.udp_client import SimpleUDPClient

from papac_net.wire import contract as c
from papac_net.wire.codec import decode, encode
from papac_net.wire.session import open_session


def _loop(procs, tmp_path, trials, seed=0):
    rec = tmp_path / "trials.jsonl"
    procs.start("task", "task", "--trials", str(trials), "--seed", str(seed), "--records", str(rec), listen=True)
    procs.start("tracker", "tracker-bridge", "--source", "sim", "--seed", str(seed + 7))
    procs.start("agent", "agent", "--seed", str(seed + 3))
    return rec


def test_demo_30_trials_in_the_bands(tmp_path, watch):
    watch.add_dir(tmp_path / "run")
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "papac_net.cli",
            "demo",
            "--trials",
            "30",
            "--seed",
            "3",
            "--json",
            "--out",
            str(tmp_path / "run"),
            "--timeout",
            "400",
        ],
        capture_output=True,
        text=True,
        timeout=450,
    )
    watch.add_text("demo", out.stdout + out.stderr)
    assert out.returncode == 0, out.stderr[-3000:] + out.stdout[-2000:]
    s = json.loads(out.stdout.strip().splitlines()[-1])
    assert s["trials_requested"] == 30 and s["trials_completed"] == 30
    # The core's bands, widened for 30 trials (binomial SD of a share ~0.09 at n = 30).
    assert 0.25 <= s["agent_pick_share"] <= 0.75
    assert 0.0 <= s["agent_pass_rate"] <= 0.4
    assert 2.3 <= s["trial_time_mean_s"] <= 3.8
    assert s["peak_speed_first_half_share"] >= 0.85
    assert s["restarts"] == {"task": 0, "agent": 0, "tracker": 0}


def test_kill9_agent_mid_trial_task_survives_and_session_completes(procs, tmp_path):
    rec = _loop(procs, tmp_path, trials=8, seed=11)
    assert wait_for(lambda: len(records(rec)) >= 2, 60), procs.log("task")
    time.sleep(1.2)  # mid-trial
    procs.procs["agent"].send_signal(signal.SIGKILL)
    procs.procs["agent"].wait(5)
    time.sleep(1.0)
    assert procs.procs["task"].poll() is None, "the task died with the agent"
    procs.start("agent2", "agent", "--seed", "99")
    assert wait_for(lambda: procs.procs["task"].poll() is not None, 120), procs.log("task")
    assert procs.procs["task"].returncode == 0, procs.log("task")
    rs = records(rec)
    assert [r["trial"] for r in rs] == list(range(8)), "a trial record was lost or duplicated"
    assert all(r["completed"] for r in rs), [r["trial"] for r in rs if not r["completed"]]
    assert "present" in procs.log("agent2")  # it rejoined and saw the co-actor via liveliness


def test_malformed_payloads_on_every_subscribed_key_are_rejected_counted_and_survived(procs, tmp_path):
    rec = _loop(procs, tmp_path, trials=5, seed=5)
    table = procs.table
    keys = [c.tracker_hand_key(table, "human"), c.hand_actual_key(table, "papac"), c.task_state_key(table)]
    status: dict[str, dict] = {}
    s = open_session(connect=[procs.endpoint])
    try:

        def on_status(sample):
            status[str(sample.key_expr)] = decode("node_status", bytes(sample.payload.to_bytes()))

        sub = s.declare_subscriber(f"papac/{table}/status/**", on_status)
        assert wait_for(lambda: len(records(rec)) >= 1, 60), procs.log("task")
        # Peers do not forward for each other: garbage reaches a node only over a direct
        # link, which gossip sets up shortly after connecting.  Wait for all three links
        # (and a status from each node) so every payload sent is one the node can count.
        assert wait_for(lambda: len(list(s.info.peers_zid())) >= 3 and len(status) >= 3, 10), status.keys()
        bad = malformed()  # malformed as tracker_hand, hand_actual and task_state alike
        for _ in range(3):
            for key in keys:
                for payload in bad.values():
                    # BLOCK, not zenoh's default DROP: under a burst (nine 70 kB payloads)
                    # a dropped put would be a payload no node could count.
                    s.put(key, payload, congestion_control=zenoh.CongestionControl.BLOCK)
                    time.sleep(0.002)
            time.sleep(0.3)
        assert wait_for(lambda: procs.procs["task"].poll() is not None, 90), procs.log("task")
        time.sleep(0.1)
        for name, p in procs.procs.items():
            assert name == "task" or p.poll() is None, f"{name} died: {procs.log(name)[-2000:]}"
        assert procs.procs["task"].returncode == 0
        assert len(records(rec)) == 5 and all(r["completed"] for r in records(rec))
        want = 3 * len(bad)
        task_rej = status[c.node_status_key(table, "task", "table")].rejected
        agent_rej = status[c.node_status_key(table, "agent", "papac")].rejected
        tracker_rej = status[c.node_status_key(table, "tracker", "human")].rejected
        # Each node counts, per key, every malformed payload on the keys it subscribes.
        assert task_rej[keys[0]] == want and task_rej[keys[1]] == want
        assert agent_rej[keys[0]] == want and agent_rej[keys[2]] == want
        assert tracker_rej[keys[1]] == want and tracker_rej[keys[2]] == want
        assert "rejected payload" in procs.log("agent")
        sub.undeclare()
    finally:
        s.close()


def test_hostile_flood_on_every_subscribed_key_is_survived_counted_and_traceback_free(procs, tmp_path):
    """A hostile peer floods every key a node subscribes to during a real session with the
    motion bridge in the loop: malformed payloads (counted as rejections) and well-formed
    but absurd ones (a hand 9 m away, a contradicting task state, nil optional fields)."""
    rec = tmp_path / "trials.jsonl"
    table, trials, rounds = procs.table, 4, 3
    procs.start("task", "task", "--trials", str(trials), "--seed", "6", "--records", str(rec), listen=True)
    procs.start("tracker", "tracker-bridge", "--source", "sim", "--seed", "13")
    procs.start("agent", "agent", "--seed", "9", "--bridged")
    procs.start("bridge", "motion-bridge", "--driver", "avatar", "--rate", "250", "--no-realtime")
    # key -> (kind, the nodes subscribed to it); node -> its status key.
    targets = {
        c.task_state_key(table): ("task_state", ("agent", "tracker", "bridge")),
        c.tracker_hand_key(table, "human"): ("tracker_hand", ("task", "agent", "bridge")),
        c.hand_actual_key(table, "papac"): ("hand_actual", ("task", "tracker", "agent")),
        c.bridge_state_key(table, "papac"): ("bridge_state", ("agent", "tracker")),
        c.agent_setpoint_key(table, "papac"): ("agent_setpoint", ("bridge",)),
    }
    status_keys = {
        "task": c.node_status_key(table, "task", "table"),
        "agent": c.node_status_key(table, "agent", "papac"),
        "tracker": c.node_status_key(table, "tracker", "human"),
        "bridge": c.node_status_key(table, "bridge", "papac"),
    }
    bad = {key: malformed(kind) for key, (kind, _) in targets.items()}
    odd = {key: absurd(kind) for key, (kind, _) in targets.items()}
    status: dict[str, dict] = {}
    s = open_session(connect=[procs.endpoint])
    try:

        def on_status(sample):
            raw = bytes(sample.payload.to_bytes())
            decode("node_status", raw)  # a node's status honours the contract
            status[str(sample.key_expr)] = msgpack.unpackb(raw)  # read as a map: fields beyond the codec's too

        s.declare_subscriber(f"papac/{table}/status/**", on_status)
        assert wait_for(lambda: len(records(rec)) >= 1, 60), procs.log("task")[-2000:]
        # Garbage reaches a node only over a direct link (peers do not forward): wait for
        # a link to every node, and a status from each.
        assert wait_for(lambda: len(list(s.info.peers_zid())) >= 4 and len(status) >= 4, 10), status.keys()
        for _ in range(rounds):
            for key in targets:
                for payload in [*bad[key].values(), *odd[key].values()]:
                    s.put(key, payload, congestion_control=zenoh.CongestionControl.BLOCK)
                    time.sleep(0.001)
            time.sleep(0.4)
        assert wait_for(lambda: procs.procs["task"].poll() is not None, 120), procs.log("task")[-2000:]
        assert procs.procs["task"].returncode == 0, procs.log("task")[-2000:]
        for name in ("agent", "tracker", "bridge"):
            assert procs.alive(name), f"{name} died: {procs.log(name)[-2000:]}"
        assert sorted(r["trial"] for r in records(rec)) == list(range(trials)), "a trial lost or recorded twice"

        def counted(node: str) -> dict[str, int]:
            return (status.get(status_keys[node]) or {}).get("rejected", {})

        # Every node counts every malformed payload on each key it subscribes (a node may
        # also reject some of the absurd ones; never more).
        for key, (_kind, nodes) in targets.items():
            lo, hi = rounds * len(bad[key]), rounds * (len(bad[key]) + len(odd[key]))
            for node in nodes:
                assert wait_for(lambda n=node, k=key, lo=lo: counted(n).get(k, 0) >= lo, 5), (
                    node,
                    key,
                    counted(node).get(key),
                    lo,
                )
                assert counted(node)[key] <= hi, (node, key, counted(node)[key], hi)
        # A zone that decodes but is no zone (a zero tail) is refused, on top of the
        # malformed payloads, by both nodes that steer by the arm's base, with the same checks:
        # the two counts agree.
        key = c.bridge_state_key(table, "papac")

        def both() -> tuple[int, int]:
            return counted("agent").get(key, 0), counted("tracker").get(key, 0)

        assert wait_for(lambda: both()[0] == both()[1] >= rounds * (len(bad[key]) + 1), 5), both()
        # And each says how many of its callbacks raised on input that passed decoding.
        for node, key in status_keys.items():
            errors = status[key].get("errors")
            assert isinstance(errors, dict), f"{node}'s status carries no errors map: {sorted(status[key])}"
            assert all(isinstance(k, str) and isinstance(v, int) and v >= 0 for k, v in errors.items()), errors
    finally:
        s.close()


def test_osc_source_driven_by_python_osc_moves_the_coactors_hand_in_the_task(procs, tmp_path):
    port = free_udp_port()
    rec = tmp_path / "trials.jsonl"
    procs.start("task", "task", "--trials", "1", "--records", str(rec), listen=True)
    procs.start("tracker", "tracker-bridge", "--source", "osc", "--osc-port", str(port))
    table = procs.table
    s = open_session(connect=[procs.endpoint])
    events: list = []
    state: dict = {}  # "msg": the latest task state
    stop = threading.Event()
    try:
        s.declare_subscriber(
            c.task_events_key(table), lambda smp: events.append(decode("task_events", bytes(smp.payload.to_bytes())))
        )
        s.declare_subscriber(
            c.task_state_key(table), lambda smp: state.update(msg=decode("task_state", bytes(smp.payload.to_bytes())))
        )
        agent_pub = s.declare_publisher(c.hand_actual_key(table, "papac"))

        def agent_hand():  # a still agent hand at its rest, so the session can start
            seq = 0
            while not stop.is_set():
                agent_pub.put(encode("hand_actual", seq=seq, p=[0.3, 0.15, 0.0]))
                seq += 1
                time.sleep(0.01)

        threading.Thread(target=agent_hand, daemon=True).start()
        osc = SimpleUDPClient("127.0.0.1", port)
        start = (0.3, 0.686)
        assert wait_for(
            lambda: (
                (osc.send_message("/papac/human/hand", [*start, 0.0]) or True)
                and "msg" in state
                and state["msg"].phase == "free"
            ),
            20,
        ), procs.log("task") + procs.log("tracker")
        disc = state["msg"].disc.p
        for i in range(1, 101):  # 1 s straight to the disc
            f = i / 100
            osc.send_message(
                "/papac/human/hand", [start[0] + f * (disc[0] - start[0]), start[1] + f * (disc[1] - start[1]), 0.0]
            )
            time.sleep(0.01)
        assert wait_for(lambda: any(e.kind == "pick" for e in events), 5), events
        pick = next(e for e in events if e.kind == "pick")
        assert pick.actor == "human"
        assert wait_for(lambda: state["msg"].disc is not None and state["msg"].disc.holder == "human", 2)
        hx, hy, _ = state["msg"].hands["human"]
        assert math.hypot(hx - disc[0], hy - disc[1]) < 0.06
    finally:
        stop.set()
        s.close()


def _demo(tmp_path, watch, *extra):
    """``papac demo`` with its run folder under tmp_path (never a /tmp/papac-demo-* of its own)."""
    run = tmp_path / "run"
    p = subprocess.Popen(
        [sys.executable, "-m", "papac_net.cli", "demo", "--out", str(run), "--json", *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    outputs: list[str] = []

    def finish(timeout: float) -> tuple[str, str]:
        """Wait for the demo to exit: its (stdout, stderr), kept for the traceback check."""
        out, err = p.communicate(timeout=timeout)
        outputs.append(out + err)
        return out, err

    def stop() -> None:  # a test that failed early must not leave the demo running
        if p.returncode is None and p.poll() is None:
            p.send_signal(signal.SIGINT)
            try:
                finish(30)
            except subprocess.TimeoutExpired:
                p.kill()
                finish(10)

    watch.add(lambda: [("demo", "".join(outputs))], stop=stop)
    watch.add_dir(run)
    assert wait_for(lambda: (run / "pids.json").exists() and len(records(run / "trials.jsonl")) >= 1, 60)
    return p, run, finish


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # A zombie still answers kill(0); it is gone for our purposes once reaped or defunct.
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split()[2] != "Z"
    except FileNotFoundError:
        return False


def test_demo_ctrl_c_stops_every_child(tmp_path, watch):
    p, run, finish = _demo(tmp_path, watch, "--trials", "50")
    pids = json.loads((run / "pids.json").read_text())
    p.send_signal(signal.SIGINT)
    out, err = finish(30)
    assert p.returncode == 130
    assert wait_for(lambda: not any(_alive(pid) for pid in pids.values()), 10), pids
    assert "measure" in out  # it still reports what was done


def test_demo_reports_a_dead_child_and_fails_without_restart(tmp_path, watch):
    p, run, finish = _demo(tmp_path, watch, "--trials", "50")
    pids = json.loads((run / "pids.json").read_text())
    os.kill(pids["agent"], signal.SIGKILL)
    out, err = finish(30)
    assert p.returncode == 1 and "agent died" in err
    assert wait_for(lambda: not any(_alive(pid) for pid in pids.values()), 10)


def test_demo_restart_supervises_a_dead_child_to_the_end(tmp_path, watch):
    p, run, finish = _demo(tmp_path, watch, "--trials", "4", "--restart")
    pids = json.loads((run / "pids.json").read_text())
    os.kill(pids["tracker"], signal.SIGKILL)
    out, err = finish(120)
    assert p.returncode == 0, err[-2000:]
    s = json.loads(out.strip().splitlines()[-1])
    assert s["trials_completed"] == 4 and s["restarts"]["tracker"] == 1
    assert "restarting tracker" in err
