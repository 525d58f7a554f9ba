"""Sessions that survive a crash, and the experimenter's controls: real processes, real
Zenoh on loopback."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from collections import Counter

import msgpack
from netutil import records, wait_for

from papac_net.task import journal as jr
from papac_net.task import load_task_config
from papac_net.task.layout import default_layout_path
from papac_net.wire import contract as c
from papac_net.wire.codec import decode


def task_args(rec, trials=5, seed=5, *extra):
    return ("task", "--trials", str(trials), "--seed", str(seed), "--records", str(rec), *extra)


def start_loop(procs, rec, trials=5, seed=5):
    procs.start("task", *task_args(rec, trials, seed), listen=True)
    procs.start("tracker", "tracker-bridge", "--source", "sim", "--seed", str(seed + 7))
    procs.start("agent", "agent", "--seed", str(seed + 3))


def journal_lines(rec):
    """Every complete line of the records file (a line being written is left out)."""
    out = []
    for x in rec.read_text().splitlines() if rec.exists() else []:
        try:
            out.append(json.loads(x))
        except ValueError:
            pass
    return out


def assert_each_trial_once(rec, trials):
    trs = records(rec)
    counts = Counter(r["trial"] for r in trs)
    assert sorted(counts) == list(range(trials)) and set(counts.values()) == {1}, counts
    return trs


def run_task(*args, timeout=60):
    return subprocess.run(
        [sys.executable, "-m", "papac_net.cli", *args], capture_output=True, text=True, timeout=timeout
    )


def test_kill9_task_mid_trial_then_the_same_command_resumes(procs, tmp_path):
    rec = tmp_path / "run" / "trials.jsonl"
    start_loop(procs, rec, trials=5)
    assert wait_for(lambda: len(records(rec)) >= 2, 90), procs.log("task")
    # Mid-trial: the next trial's start marker is in the journal, its record is not.
    n = len(records(rec))
    assert wait_for(lambda: any(d.get("record") == "start" and d["trial"] == n for d in journal_lines(rec)), 30)
    procs.procs["task"].send_signal(signal.SIGKILL)
    procs.procs["task"].wait(10)
    time.sleep(1.0)
    assert procs.alive("agent") and procs.alive("tracker")
    t_restart = time.monotonic()
    procs.start("task", *task_args(rec, 5), listen=True)
    starts = lambda: [d for d in journal_lines(rec) if d.get("record") == "start" and d["trial"] == n]  # noqa: E731
    assert wait_for(lambda: len(starts()) == 2, 60), procs.log("task")
    print(f"resume: the interrupted trial starts again {time.monotonic() - t_restart:.2f} s after the restart")
    assert wait_for(lambda: procs.procs["task"].poll() is not None, 150), procs.log("task")
    assert procs.procs["task"].returncode == 0, procs.log("task")
    trs = assert_each_trial_once(rec, 5)
    assert [r["trial"] for r in trs if r["retry"]] == [n]
    assert all(r["completed"] for r in trs)
    lines = journal_lines(rec)
    assert lines[0]["record"] == "header" and [d for d in lines if d.get("record") == "header"] == [lines[0]]
    assert lines[-1]["record"] == "end" and lines[-1]["reason"] == "completed"
    assert "resuming session" in procs.log("task")
    assert procs.alive("agent") and procs.alive("tracker")
    for r in trs:  # UTC wall clock beside the monotonic times
        assert r["t_start_utc"].endswith("+00:00") and r["t_end_utc"] > r["t_start_utc"]
    info = json.loads((rec.parent / "session.json").read_text())
    assert info["session"] == lines[0]["session"] and info["version"]
    assert info["command"][:2] == ["papac", "task"]
    assert (rec.parent / "layout.toml").read_text() == default_layout_path().read_text()


def _session_file(tmp_path, seed=5, trials=4):
    """A records file of a session that has run one trial (header, start, record)."""
    cfg = load_task_config()
    rec = tmp_path / "trials.jsonl"
    h = jr.make_header(
        seed=seed, trials=trials, actors=("papac", "human"), layout=cfg.layout, protocol=cfg.protocol, table="x"
    )
    trial = {"trial": 0, "block": 0, "target": 1, "disc_y": 0.4, "sides": {"papac": "A", "human": "B"}}
    trial.update(t_start=1.0, completed=True, t_end=3.0, picks=[], passes=[], paths={})
    rec.write_text("\n".join(json.dumps(x) for x in (h, {"record": "start", "trial": 0}, trial)) + "\n")
    return rec, h


def test_another_sessions_file_is_refused_naming_what_differs(tmp_path, watch):
    rec, _ = _session_file(tmp_path, seed=5)
    before = rec.read_text()
    out = run_task(*task_args(rec, 4, 6), "--table", "refuse")
    watch.add_text("task", out.stdout + out.stderr)
    assert out.returncode == 2, out.stderr
    assert "seed" in out.stderr and "--new-session" in out.stderr and "Traceback" not in out.stderr
    assert rec.read_text() == before  # nothing lost
    out = run_task(*task_args(rec, 4, 5), "--participant", "P07", "--table", "refuse")
    assert out.returncode == 2 and "participant" in out.stderr
    out = run_task(*task_args(rec, 4, 5), "--participant", "P 07/x", "--table", "refuse")
    assert out.returncode == 2 and "argument --participant" in out.stderr and "Traceback" not in out.stderr
    out = run_task(*task_args(rec, 5, 5), "--table", "refuse")
    assert out.returncode == 2 and "differs in trials" in out.stderr


def test_new_session_moves_the_old_file_aside(procs, tmp_path):
    rec, old_header = _session_file(tmp_path, seed=5)
    before = rec.read_text()
    procs.start("task", *task_args(rec, 2, 9, "--new-session", "--participant", "P01"), listen=True)
    assert wait_for(lambda: rec.exists() and journal_lines(rec)[0].get("seed") == 9, 30), procs.log("task")
    aside = list(tmp_path.glob("trials.jsonl.old-*"))
    assert len(aside) == 1 and aside[0].read_text() == before
    h = journal_lines(rec)[0]
    assert h["participant"] == "P01" and h["session"] != old_header["session"]


def test_a_line_cut_short_by_a_crash_is_dropped_and_the_session_resumes(procs, tmp_path):
    rec, header = _session_file(tmp_path, seed=5, trials=3)
    with rec.open("a") as fh:
        fh.write('{"record":"start","trial":1,"t_u')  # the crash hit mid-write
    procs.start("task", *task_args(rec, 3, 5), listen=True)
    procs.start("tracker", "tracker-bridge", "--source", "sim", "--seed", "12")
    procs.start("agent", "agent", "--seed", "8")
    assert wait_for(lambda: procs.procs["task"].poll() is not None, 150), procs.log("task")
    assert procs.procs["task"].returncode == 0, procs.log("task")
    assert "cut short by a crash" in procs.log("task")
    assert [p.read_text() for p in tmp_path.glob("trials.jsonl.truncated-*")] == ['{"record":"start","trial":1,"t_u']
    trs = assert_each_trial_once(rec, 3)
    assert not any(r.get("retry") for r in trs)  # trial 1's start never made it to disk
    assert journal_lines(rec)[0] == header


def _events(sessions, procs, got):
    s = sessions(connect=[procs.endpoint])
    s.declare_subscriber(
        c.task_events_key(procs.table), lambda smp: got.append((time.monotonic(), decode("task_events", smp.payload)))
    )
    return s


def ctl(procs, command, *extra):
    return run_task(
        "ctl", command, "--table", procs.table, "--connect", procs.endpoint, "--by", "exp1", *extra, timeout=60
    )


def test_ctl_pause_holds_the_next_trial_resume_lets_it_go_abort_ends(procs, tmp_path, sessions, watch):
    rec = tmp_path / "trials.jsonl"
    start_loop(procs, rec, trials=6, seed=2)
    got: list = []
    s = _events(sessions, procs, got)
    statuses: list = []
    s.declare_subscriber(
        c.node_status_key(procs.table, "task", "table"), lambda smp: statuses.append(decode("node_status", smp.payload))
    )
    assert wait_for(lambda: len(records(rec)) >= 1, 90), procs.log("task")
    out = ctl(procs, "pause", "--note", "a break")
    watch.add_text("ctl pause", out.stdout + out.stderr)
    assert out.returncode == 0 and out.stdout.startswith("paused"), out.stdout + out.stderr
    # The trial running when the pause came finishes; after it, nothing starts.
    n_paused = len(records(rec))
    assert wait_for(lambda: len(records(rec)) > n_paused or not _running(got), 30)
    time.sleep(0.5)
    held_from, n_held = time.monotonic(), len(records(rec))
    time.sleep(4.0)
    assert not [e for t, e in got if t > held_from and e.kind == "trial_start"], "a trial started while paused"
    assert len(records(rec)) == n_held
    # Malformed control payloads: rejected, counted, and the task carries on.
    pub = s.declare_publisher(c.task_control_key(procs.table))
    bad = [b"garbage", msgpack.packb({"v": 1, "t": 1.0, "seq": 0, "command": "dance", "by": "x"})]
    bad.append(msgpack.packb({"v": 1, "t": 1.0, "seq": 0, "command": "abort", "by": "a/b"}))
    bad.append(msgpack.packb({"v": 1, "t": 1.0, "seq": 0, "command": "abort"}))
    for b in bad:
        pub.put(b)
    key = c.task_control_key(procs.table)
    assert wait_for(lambda: statuses and statuses[-1].rejected.get(key, 0) >= len(bad), 10), statuses[-1:]
    assert procs.alive("task")
    out = ctl(procs, "resume")
    assert out.returncode == 0 and out.stdout.startswith("resumed"), out.stdout + out.stderr
    resumed_at = time.monotonic()
    assert wait_for(lambda: [e for t, e in got if t > resumed_at and e.kind == "trial_start"], 30)
    out = ctl(procs, "abort")
    assert out.returncode == 0 and out.stdout.startswith("aborted"), out.stdout + out.stderr
    assert wait_for(lambda: procs.procs["task"].poll() is not None, 60), procs.log("task")
    assert procs.procs["task"].returncode == 0
    end = journal_lines(rec)[-1]
    assert end["record"] == "end" and end["reason"] == "aborted"
    assert end["trials_recorded"] == len(records(rec)) < 6
    assert_each_trial_once(rec, len(records(rec)))
    acks = [(e.kind, e.actor) for _, e in got if e.kind in ("paused", "resumed", "aborted")]
    assert ("paused", "exp1") in acks and ("resumed", "exp1") in acks and ("aborted", "exp1") in acks
    # The aborted session is not resumed by the same command.
    again = run_task(*task_args(rec, 6, 2), "--table", procs.table)
    assert again.returncode == 2 and "aborted" in again.stderr


def _running(got) -> bool:
    """A trial is running: the last trial_start came after the last complete/abandon."""
    last = {e.kind: t for t, e in got if e.kind in ("trial_start", "complete", "abandon")}
    return last.get("trial_start", -1) > max(last.get("complete", -1), last.get("abandon", -1))


def test_ctl_without_a_task_is_not_acknowledged(procs, tmp_path):
    out = ctl(procs, "pause", "--timeout", "1.5")
    assert out.returncode == 1 and "no acknowledgement" in out.stdout


def _pid(run, name):
    """The child's pid from the demo's pids.json (None while the demo rewrites it)."""
    try:
        return json.loads((run / "pids.json").read_text())[name]
    except (OSError, ValueError, KeyError):
        return None


def test_demo_restart_resumes_after_its_task_agent_and_tracker_children_die(tmp_path, watch):
    run = tmp_path / "run"
    watch.add_dir(run)
    cmd = [sys.executable, "-m", "papac_net.cli", "demo", "--trials", "6", "--seed", "4", "--out", str(run)]
    cmd += ["--restart", "--json", "--timeout", "400", "--participant", "P03", "--condition", "C1"]
    err_path = tmp_path / "demo.stderr"
    rec = run / "trials.jsonl"

    def why() -> str:
        logs = "".join(f"\n--- {p.name}\n{p.read_text()[-1500:]}" for p in sorted(run.glob("*.log")))
        return err_path.read_text()[-2000:] + logs

    with err_path.open("w") as err_fh:
        demo = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=err_fh, text=True)
        try:
            for name, after in (("task", 1), ("agent", 2), ("tracker", 3)):
                assert wait_for(lambda a=after: len(records(rec)) >= a, 150), (name, why())
                if name == "task":  # mid-trial: the next start marker is written
                    assert wait_for(lambda: journal_lines(rec)[-1].get("record") == "start", 30), why()
                pid = wait_for(lambda n=name: _pid(run, n), 10)
                subprocess.run(["kill", "-9", str(pid)], check=True)
                time.sleep(0.5)
            out, _ = demo.communicate(timeout=420)
        finally:
            if demo.poll() is None:
                demo.kill()
                demo.communicate()
    err = err_path.read_text()
    watch.add_text("demo", out + err)
    assert demo.returncode == 0, why()
    s = json.loads(out.strip().splitlines()[-1])
    assert s["trials_completed"] == 6 and s["restarts"] == {"task": 1, "agent": 1, "tracker": 1}, (s, why())
    trs = assert_each_trial_once(rec, 6)
    assert sum(1 for r in trs if r["retry"]) == 1, trs
    h = journal_lines(rec)[0]
    assert (h["participant"], h["condition"]) == ("P03", "C1")
    info = json.loads((run / "session.json").read_text())
    assert info["command"][:2] == ["papac", "demo"] and info["participant"] == "P03"
    assert (run / "params.toml").exists() and (run / "layout.toml").exists()
