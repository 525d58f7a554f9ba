"""papac demo --secure: real node processes as clients of a router requiring mutual
TLS, with the access control generated for exactly the nodes the demo runs."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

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


def test_secure_demo_completes_its_trials_through_the_tls_router(tmp_path: Path, watch) -> None:
    run = tmp_path / "secure"
    r = _demo(tmp_path, "--secure", "--out", str(run))
    watch.add_text("papac demo --secure", r.stdout + r.stderr)
    watch.add_dir(run)
    assert r.returncode == 0, r.stderr[-3000:]
    secure = json.loads(r.stdout.strip().splitlines()[-1])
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
    assert not list(tmp_path.glob("papac-certs-*"))

    # The same figures as the plain demo: the same summary, every trial completed.
    plain_run = tmp_path / "plain"
    p = _demo(tmp_path, "--out", str(plain_run))
    watch.add_text("papac demo", p.stdout + p.stderr)
    assert p.returncode == 0, p.stderr[-3000:]
    plain = json.loads(p.stdout.strip().splitlines()[-1])
    assert set(plain) == set(secure)
    assert plain["trials_completed"] == 3
    assert _rows(r.stdout) == _rows(p.stdout)
    # Seeded, so the same trials; real time, so the times differ by the machine's jitter only.
    ratio = secure["trial_time_mean_s"] / plain["trial_time_mean_s"]
    assert 0.7 < ratio < 1.3, (secure, plain)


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
