"""Helpers for tests of the router topology: ``papac router`` and client nodes.

Processes are registered with a :class:`netutil.Procs`, so they share its log files,
its clean-up and the end-of-test traceback check.
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

from netutil import Procs, wait_for

from papac_net.wire import session as ws

CLIENT_CONFIG = str(ws.CLIENT_CONFIG)


def _popen(procs: Procs, name: str, argv: list[str]) -> subprocess.Popen:
    with (procs.tmp / f"{name}.log").open("ab") as log:
        p = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
    procs.procs[name] = p
    return p


def start_router(
    procs: Procs, name: str = "router", port: int | None = None, timeout: float = 15.0
) -> subprocess.Popen:
    """``papac router`` on ``port`` (default: the procs' port), waited for until it
    says it listens."""
    ep = f"tcp/127.0.0.1:{port or procs.port}"
    before = len(procs.log(name)) if (procs.tmp / f"{name}.log").exists() else 0
    p = _popen(procs, name, [sys.executable, "-m", "papac_net.cli", "router", "--listen", ep])
    ok = wait_for(lambda: "listening on" in procs.log(name)[before:] or p.poll() is not None, timeout)
    assert ok and p.poll() is None, procs.log(name)
    return p


def start_client(
    procs: Procs, name: str, *args: str, connect: str | None = None, config: str | Path = CLIENT_CONFIG
) -> subprocess.Popen:
    """``papac <args[0]> --table <procs' table> --zenoh-config <config> --connect <router>
    <args[1:]>``: a node as a client of the router (default: deploy/zenoh-client.json5,
    the procs' port)."""
    ep = connect or procs.endpoint
    argv = [sys.executable, "-m", "papac_net.cli", args[0], "--table", procs.table]
    argv += ["--zenoh-config", str(config), "--connect", ep, *args[1:]]
    return _popen(procs, name, argv)


def trio(procs: Procs, tmp: Path, trials: int, seed: int = 0, bridged: bool = False) -> Path:
    """task, agent and simulated-human tracker bridge as clients; the records path."""
    rec = tmp / "trials.jsonl"
    start_client(procs, "task", "task", "--trials", str(trials), "--seed", str(seed), "--records", str(rec))
    start_client(procs, "tracker", "tracker-bridge", "--source", "sim", "--seed", str(seed + 7))
    agent = ["agent", "--seed", str(seed + 3)] + (["--bridged"] if bridged else [])
    start_client(procs, "agent", *agent)
    return rec


def wait_exit(p: subprocess.Popen, timeout: float) -> int | None:
    """The process's exit code once it exits, None if it is still running after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while p.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    return p.poll()
