"""Nodes run by hand say what they do: where they connect, what they wait for, who comes
and goes."""

from __future__ import annotations

import signal
import subprocess
import sys

from netutil import free_tcp_port, wait_for


def test_a_lonely_agent_says_what_it_waits_for_and_who_arrives(procs, watch, tmp_path):
    port = free_tcp_port()  # nothing listens there yet
    log = tmp_path / "agent.log"
    with log.open("w") as out:
        agent = subprocess.Popen(
            [sys.executable, "-m", "papac_net.cli", "agent", "--table", procs.table, "--connect",
             f"tcp/127.0.0.1:{port}", "--listen", "tcp/127.0.0.1:0"],
            stdout=out, stderr=subprocess.STDOUT,
        )  # fmt: skip
    watch.add(lambda: [("agent", log.read_text(errors="replace"))], stop=lambda: agent.poll() or agent.kill())
    try:
        text = log.read_text
        assert wait_for(lambda: f"no peer yet: still trying tcp/127.0.0.1:{port}" in text(), 20), text()
        assert "waiting for the task's state" in text()
        assert f"connect ['tcp/127.0.0.1:{port}']" in text()  # the session's endpoints, at start
        procs.port = port
        procs.start("task", "task", "--trials", "1", "--records", str(tmp_path / "t.jsonl"), listen=True)
        assert wait_for(lambda: "task table is here" in text(), 20), text()
        procs.procs["task"].send_signal(signal.SIGTERM)
        assert wait_for(lambda: "task table is gone" in text(), 20), text()
    finally:
        agent.send_signal(signal.SIGTERM)
        agent.wait(10)
