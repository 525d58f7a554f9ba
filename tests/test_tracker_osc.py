"""The OSC tracker source as a lab meets it: it says where it listens, refuses bad
messages by reason on the tracker's status key, and refuses a port in use by name."""

from __future__ import annotations

import socket
import subprocess
import sys

import msgpack
from netutil import free_udp_port, wait_for
from pythonosc.udp_client import SimpleUDPClient

from papac_net.wire import contract as c


def test_rejected_osc_messages_are_counted_by_reason_on_the_status_key(procs, sessions):
    port = free_udp_port()
    s = sessions(listen=[procs.endpoint], connect=[])
    status: list[dict] = []
    s.declare_subscriber(
        c.node_status_key(procs.table, "tracker", "human"),
        lambda smp: status.append(msgpack.unpackb(smp.payload.to_bytes())),
    )
    procs.start("tracker", "tracker-bridge", "--source", "osc", "--osc-port", str(port))
    assert wait_for(lambda: status, 20), procs.log("tracker")
    osc = SimpleUDPClient("127.0.0.1", port)
    bad = [
        ("/papac/human/hand", [0.1, 0.2]),  # arity
        ("/papac/human/hand", [0.1, 0.2, 0.3, 0.4]),  # arity
        ("/papac/human/hand", [0.1, float("nan"), 0.0]),  # value
        ("/papac/human/hand", [0.1, 99.0, 0.0]),  # value: 99 m is no hand on a table
        ("/papac/human/hand", ["x", 0.2, 0.0]),  # type
        ("/papac/robot/hand", [0.1, 0.2, 0.0]),  # actor
        ("/somewhere/else", [0.1, 0.2, 0.0]),  # address
    ]
    for address, args in bad:
        osc.send_message(address, args)
    key = f"osc/127.0.0.1:{port}"
    want = {"arity": 2, "value": 2, "type": 1, "actor": 1, "address": 1}
    assert wait_for(lambda: status[-1]["rejected"].get(key) == sum(want.values()), 10), status[-1]
    log = procs.log("tracker")
    assert f"osc: listening on udp 127.0.0.1:{port} for /papac/human/hand" in log
    assert "rejected input (osc" in log  # logged, rate-limited like wire rejections
    assert procs.procs["tracker"].poll() is None


def test_an_osc_port_in_use_is_refused_by_name(tmp_path):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as taken:
        taken.bind(("127.0.0.1", 0))
        port = taken.getsockname()[1]
        out = subprocess.run(
            [
                sys.executable,
                "-m",
                "papac_net.cli",
                "tracker-bridge",
                "--source",
                "osc",
                "--osc-port",
                str(port),
                "--connect",
                "tcp/127.0.0.1:9",
                "--listen",
                "tcp/127.0.0.1:0",
            ],
            capture_output=True,
            text=True,
            timeout=60,
        )
    assert out.returncode != 0 and "Traceback" not in out.stderr, out.stderr
    assert f"--osc-port 127.0.0.1:{port}" in out.stderr and "in use" in out.stderr, out.stderr
