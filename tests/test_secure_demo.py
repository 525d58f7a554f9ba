"""papac demo --secure: real node processes as clients of a router requiring mutual
TLS, with the access control generated for exactly the nodes the demo runs."""

from __future__ import annotations

import json
import os
import re
import signal
import stat
import subprocess
import sys
from pathlib import Path

from netutil import records, wait_for

from papac_net.secure.demo import secure_argv


def _demo(tmp: Path, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "TMPDIR": str(tmp)}  # where the certificates' temporary folder goes
    return subprocess.run(
        [sys.executable, "-m", "papac_net.cli", "demo", "--trials", "3", "--json", "--timeout", "240", *args],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
        stdin=subprocess.DEVNULL,
    )


def _rows(stdout: str) -> list[str]:
    """The results table's row labels (the text before the first run of spaces)."""
    return [re.split(r"\s{2,}", line.strip())[0] for line in stdout.splitlines()[:-1] if line.strip()]


def _trials(run: Path) -> list[dict]:
    return [d for d in records(run / "trials.jsonl")]


def _ctl(config: str, table: str, command: str) -> subprocess.CompletedProcess:
    argv = [sys.executable, "-m", "papac_net.cli", "ctl", command, "--table", table, "--timeout", "60"]
    return subprocess.run([*argv, "--zenoh-config", config], capture_output=True, text=True, timeout=120)


def test_secure_demo_completes_its_trials_through_the_tls_router(tmp_path: Path, watch) -> None:
    run = tmp_path / "secure"
    err = tmp_path / "secure-stderr.txt"
    argv = [sys.executable, "-m", "papac_net.cli", "demo", "--trials", "3", "--json", "--timeout", "240"]
    with err.open("wb") as f:
        demo = subprocess.Popen(
            [*argv, "--secure", "--out", str(run)],
            stdout=subprocess.PIPE,
            stderr=f,
            stdin=subprocess.DEVNULL,
            env={**os.environ, "TMPDIR": str(tmp_path)},  # where the certificates' folder goes
            text=True,
        )
    watch.add(lambda: [("papac demo --secure", err.read_text(errors="replace"))], stop=demo.kill)
    line = re.compile(r"certificates in (\S+) until the demo ends.* --table (\S+) --zenoh-config (\S+)")
    m = wait_for(lambda: line.search(err.read_text(errors="replace")), 120)
    assert m, err.read_text()
    certs, table, ctl_config = Path(m[1]), m[2], m[3]
    # The certificates' folder is where this test looks, private, and holds no CA key.
    assert certs.parent == tmp_path and certs.name.startswith("papac-certs-")
    assert stat.S_IMODE(certs.stat().st_mode) == 0o700
    assert not (certs / "ca-private").exists() and (certs / "router-main.key").is_file()
    assert Path(ctl_config) == certs / "demo-ctl.json5"
    # The experimenter's certificate works on the demo's table.
    pause = _ctl(ctl_config, table, "pause")
    assert pause.returncode == 0 and pause.stdout.startswith("paused"), pause
    resume = _ctl(ctl_config, table, "resume")
    assert resume.returncode == 0 and resume.stdout.startswith("resumed"), resume
    stdout, _ = demo.communicate(timeout=300)
    stderr = err.read_text()
    watch.add_dir(run)
    assert demo.returncode == 0, stderr[-3000:]
    secure = json.loads(stdout.strip().splitlines()[-1])
    assert secure["trials_completed"] == secure["trials_requested"] == 3
    assert secure["restarts"] == {"router": 0, "task": 0, "agent": 0, "tracker": 0}
    # Every node was a TLS client of the router, and nothing else.
    router = (run / "router.log").read_text()
    assert len(re.findall(r"connected: \S+ \(client\) from tls/127\.0\.0\.1:\d+", router)) >= 3, router
    for name in ("task", "agent", "tracker"):
        log = (run / f"{name}.log").read_text()
        m = re.search(r"\(client\): listen \[\], connect \['(tls/127\.0\.0\.1:\d+)'\]", log)
        assert m is not None, f"{name} did not connect by TLS: {log[:2000]}"
        assert "tcp/" not in log.split("\n", 3)[0]
    # The certificates lived only as long as the run.
    assert not certs.exists()

    # The same trials as the plain demo: the same summary, the same seeded sequence of
    # targets, every trial completed within the protocol's time limit.
    plain_run = tmp_path / "plain"
    p = _demo(tmp_path, "--out", str(plain_run))
    watch.add_text("papac demo", p.stdout + p.stderr)
    assert p.returncode == 0, p.stderr[-3000:]
    plain = json.loads(p.stdout.strip().splitlines()[-1])
    assert set(plain) == set(secure)
    assert plain["trials_completed"] == 3
    assert _rows(stdout) == _rows(p.stdout)
    plan = ("trial", "block", "target", "disc_y", "sides", "practice")
    got = {name: _trials(r) for name, r in (("secure", run), ("plain", plain_run))}
    assert [[t[k] for k in plan] for t in got["secure"]] == [[t[k] for k in plan] for t in got["plain"]]
    for name, trials in got.items():
        assert len(trials) >= 3 and all(t["completed"] and t["t_end"] > t["t_start"] for t in trials), name


def test_secure_demo_refuses_a_driver_in_one_line(tmp_path: Path) -> None:
    r = _demo(tmp_path, "--secure", "--driver", "avatar")
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "--secure" in lines[0] and "--driver" in lines[0], r.stderr


def test_secure_argv_swaps_the_endpoints_for_the_config() -> None:
    argv = [
        "papac",
        "agent",
        "--table",
        "t",
        "--connect",
        "tcp/127.0.0.1:1",
        "--listen",
        "tcp/127.0.0.1:0",
        "--id",
        "x",
    ]
    assert secure_argv(argv, Path("c/agent-x.json5")) == [
        "papac",
        "agent",
        "--table",
        "t",
        "--id",
        "x",
        "--zenoh-config",
        "c/agent-x.json5",
    ]


def test_secure_demo_hung_up_mid_run_stops_and_removes_its_certificates(tmp_path: Path, watch) -> None:
    run = tmp_path / "run"
    err = tmp_path / "stderr.txt"
    argv = [sys.executable, "-m", "papac_net.cli", "demo", "--trials", "30", "--timeout", "240", "--secure"]
    with err.open("wb") as f:
        demo = subprocess.Popen(
            [*argv, "--out", str(run)],
            stdout=subprocess.DEVNULL,
            stderr=f,
            stdin=subprocess.DEVNULL,
            env={**os.environ, "TMPDIR": str(tmp_path)},
        )
    watch.add(lambda: [("papac demo --secure", err.read_text(errors="replace"))], stop=demo.kill)
    m = wait_for(lambda: re.search(r"certificates in (\S+) until the demo ends", err.read_text(errors="replace")), 120)
    assert m, err.read_text()
    certs = Path(m[1])
    assert certs.parent == tmp_path and (certs / "tracker-human.key").is_file()
    # The run is under way (a trial recorded) when the terminal goes.
    assert wait_for(lambda: records(run / "trials.jsonl"), 120), err.read_text()[-3000:]
    pids = json.loads((run / "pids.json").read_text())

    def orphans() -> None:  # if the demo died without stopping its children, stop them
        for pid in pids.values():
            try:  # only if the pid is still this run's child (pids are reused)
                if str(certs).encode() in Path(f"/proc/{pid}/cmdline").read_bytes():
                    os.kill(pid, signal.SIGTERM)
            except (FileNotFoundError, ProcessLookupError):
                pass

    watch.add(lambda: [], stop=orphans)
    demo.send_signal(signal.SIGHUP)
    demo.wait(60)
    assert not certs.exists(), err.read_text()[-3000:]
    for name, pid in pids.items():  # every child was stopped
        assert not Path(f"/proc/{pid}").exists() or "zombie" in Path(f"/proc/{pid}/status").read_text().lower(), name
