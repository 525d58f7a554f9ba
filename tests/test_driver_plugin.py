"""A lab's own driver package, installed with pip from a folder, is selected with
``--driver`` and runs behind the real motion bridge; the package is the example in
docs/drivers.md, so the documentation cannot drift from what works."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import msgpack
from netutil import free_tcp_port, wait_for

from papac_net.wire import contract as c
from papac_net.wire.codec import Outbox

ROOT = Path(__file__).resolve().parents[1]


def _example_package(dest: Path) -> Path:
    text = (ROOT / "docs" / "drivers.md").read_text()
    blocks = re.findall(r"<!-- example: (\S+) -->\n```\w+\n(.*?)```", text, re.S)
    assert {name for name, _ in blocks} == {"pyproject.toml", "papac_probe_driver/__init__.py"}
    for name, body in blocks:
        (dest / name).parent.mkdir(parents=True, exist_ok=True)
        (dest / name).write_text(body)
    return dest


def test_an_external_driver_package_is_selected_with_driver(tmp_path, sessions, watch):
    pkg = _example_package(tmp_path / "papac-probe-driver")
    site = tmp_path / "site"
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation", "--target", str(site),
         str(pkg)],
        check=True, timeout=300,
    )  # fmt: skip
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), os.environ.get("PYTHONPATH", "")])}
    port, table, log = free_tcp_port(), "plugin", tmp_path / "probe.jsonl"
    s = sessions(listen=[f"tcp/127.0.0.1:{port}"], connect=[])
    commands: list[dict] = []
    s.declare_subscriber(
        c.bridge_command_key(table, "papac"), lambda smp: commands.append(msgpack.unpackb(smp.payload.to_bytes()))
    )
    argv = [sys.executable, "-m", "papac_net.cli", "motion-bridge", "--table", table, "--connect",
            f"tcp/127.0.0.1:{port}", "--listen", "tcp/127.0.0.1:0", "--driver", "probe",
            "--driver-option", f"log={log}", "--no-realtime", "--rate", "200"]  # fmt: skip
    out = (tmp_path / "bridge.log").open("w")
    bridge = subprocess.Popen(argv, env=env, stdout=out, stderr=subprocess.STDOUT, cwd=ROOT)
    watch.add(lambda: [("motion-bridge", (tmp_path / "bridge.log").read_text(errors="replace"))])
    try:
        setpoint = Outbox(c.Kind.AGENT_SETPOINT, s.declare_publisher(c.agent_setpoint_key(table, "papac")).put)
        # A person at the far end of the table, tracked: the bridge may move the hand.
        token = s.liveliness().declare_token(c.alive_key(table, "tracker", "human"))
        human = Outbox(c.Kind.TRACKER_HAND, s.declare_publisher(c.tracker_hand_key(table, "human")).put)
        t0 = time.monotonic()
        while time.monotonic() - t0 < 30 and not (len(commands) > 300 and abs(commands[-1]["p"][1] - 0.2) < 0.01):
            setpoint.send(p=[0.3, 0.2, 0.05], vel=[0.0, 0.0, 0.0], src_seq=-1)
            human.send(p=[-0.7, 0.75, 0.0], vel=[0.0, 0.0, 0.0])
            time.sleep(0.01)
        token.undeclare()
        assert len(commands) >= 300, (tmp_path / "bridge.log").read_text()[-2000:]
    finally:
        bridge.send_signal(signal.SIGTERM)
        bridge.wait(20)
    assert bridge.returncode == 0, (tmp_path / "bridge.log").read_text()[-2000:]
    assert wait_for(log.exists, 5)
    got = json.loads(log.read_text().splitlines()[-1])
    assert got["name"] == "probe:A" and got["commands"] >= 300
    # The bridge drove the probe's hand toward the setpoint it was sent.
    assert abs(got["last"][0] - 0.3) < 0.05 and abs(got["last"][1] - 0.2) < 0.05, got


def test_a_bad_driver_option_is_refused_by_name(tmp_path, watch):
    out = subprocess.run(
        [sys.executable, "-m", "papac_net.cli", "motion-bridge", "--driver", "avatar", "--driver-option", "ip=1",
         "--connect", "tcp/127.0.0.1:9", "--listen", "tcp/127.0.0.1:0"],
        capture_output=True, text=True, timeout=60, cwd=ROOT,
    )  # fmt: skip
    watch.add_text("motion-bridge", out.stderr)
    assert out.returncode != 0, out.stderr
    assert "--driver avatar" in out.stderr and "takes no options" in out.stderr, out.stderr
