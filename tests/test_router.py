"""``papac router`` and the router topology: every node a client of one router.

Configuration checks on the shipped files, bad input refused in one line, and real
processes: a router, then task, agent, simulated-human tracker bridge and a motion
bridge, each started with deploy/zenoh-client.json5, complete a session through it.
"""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import time

import pytest
import zenoh
from netutil import records, wait_for
from routerutil import start_client, start_router, trio, wait_exit

from papac_net.wire import session as ws


def test_shipped_router_file_equals_the_built_in_router_defaults():
    shipped = zenoh.Config.from_file(str(ws.ROUTER_CONFIG))
    for key, value in ws.ROUTER_DEFAULTS.items():
        assert json.loads(shipped.get_json(key)) == value, key


def test_router_and_client_configs_are_loopback_with_multicast_off():
    router = ws.build_config(ws.ROUTER_CONFIG, defaults=ws.ROUTER_DEFAULTS)
    client = ws.build_config(ws.CLIENT_CONFIG)
    for cfg in (router, client, ws.build_config(defaults=ws.ROUTER_DEFAULTS)):
        assert json.loads(cfg.get_json("scouting/multicast/enabled")) is False
        assert json.loads(cfg.get_json("scouting/multicast/listen")) is False
    assert json.loads(router.get_json("mode")) == "router"
    assert json.loads(router.get_json("listen/endpoints")) == [ws.ROUTER_ENDPOINT]
    assert json.loads(client.get_json("mode")) == "client"
    assert json.loads(client.get_json("connect/endpoints")) == [ws.ROUTER_ENDPOINT]
    assert json.loads(client.get_json("listen/endpoints")) == []  # a client listens on nothing
    assert json.loads(client.get_json("connect/timeout_ms")) == -1  # waits for its router
    # The router's port is not the peer topology's task port: both can run on one host.
    assert ws.ROUTER_PORT != ws.TASK_PORT


def test_a_client_file_that_is_silent_gets_the_router_endpoint(tmp_path):
    quiet = tmp_path / "client.json5"
    quiet.write_text('{ mode: "client" }')
    cfg = ws.build_config(quiet)
    assert json.loads(cfg.get_json("connect/endpoints")) == [ws.ROUTER_ENDPOINT]
    assert json.loads(cfg.get_json("listen/endpoints")) == []  # not zenoh's tcp/[::]:0
    assert json.loads(cfg.get_json("connect/timeout_ms")) == -1
    assert json.loads(cfg.get_json("scouting/multicast/enabled")) is False


def _router(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "papac_net.cli", "router", *args], capture_output=True, text=True, timeout=30
    )


def test_bad_router_input_is_one_line_exit_2(tmp_path, watch):
    mc = tmp_path / "mc.json5"
    mc.write_text('{ mode: "router", scouting: { multicast: { enabled: true } } }')
    for args, needle in (
        (["--listen", "garbage"], "--listen"),
        (["--connect", "garbage"], "--connect"),
        (["--zenoh-config", str(ws.CLIENT_CONFIG)], 'needs mode "router"'),
        (["--zenoh-config", str(tmp_path / "missing.json5")], "no such file"),
        (["--zenoh-config", str(mc)], "scouting/multicast/enabled"),
    ):
        r = _router(*args)
        watch.add_text(f"router {args}", r.stdout + r.stderr)
        assert r.returncode == 2, (args, r.returncode, r.stderr)
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: ") and needle in lines[0], (args, r.stderr)


def test_a_second_router_on_the_same_port_is_an_error(procs):
    start_router(procs)
    r = _router("--listen", procs.endpoint)
    assert r.returncode == 1 and "Address already in use" in r.stderr and "Traceback" not in r.stderr, r.stderr


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_router_logs_clients_and_exits_cleanly_on_a_signal(procs, sessions, sig):
    router = start_router(procs)
    s = sessions(config_file=str(ws.CLIENT_CONFIG), connect=[procs.endpoint])
    zid = str(s.zid())
    assert wait_for(lambda: f"connected: {zid} (client) from tcp/127.0.0.1:" in procs.log("router"), 5)
    s.close()
    assert wait_for(lambda: f"disconnected: {zid}" in procs.log("router"), 5), procs.log("router")
    router.send_signal(sig)
    assert wait_exit(router, 10) == 0, procs.log("router")
    assert "stopping" in procs.log("router")


def test_a_session_through_the_router_with_every_node_a_client(procs, tmp_path):
    """task, agent (bridged), tracker bridge and motion bridge (avatar), all clients of
    one router: the session completes, and the router saw each of them connect."""
    start_router(procs)
    trials = 3
    rec = trio(procs, tmp_path, trials=trials, seed=2, bridged=True)
    stats = tmp_path / "bridge-stats.json"
    start_client(procs, "bridge", "motion-bridge", "--driver", "avatar", "--stats", str(stats))
    task = procs.procs["task"]
    assert wait_exit(task, 120) == 0, procs.log("task")[-3000:]
    rs = records(rec)
    assert [r["trial"] for r in rs] == list(range(trials)) and all(r["completed"] for r in rs)
    for name in ("agent", "tracker", "bridge", "router"):
        assert procs.alive(name), f"{name} died: {procs.log(name)[-2000:]}"
    # Nothing but the router listens: every node is a client (four of them connected).
    assert procs.log("router").count("(client) from tcp/127.0.0.1:") >= 4, procs.log("router")
    # The bridge moved the hand (its setpoints came through the router).
    procs.procs["bridge"].send_signal(signal.SIGTERM)
    assert wait_exit(procs.procs["bridge"], 10) == 0
    s = json.loads(stats.read_text())
    assert s["periods"] > 0 and math.isfinite(s["setpoint_to_command_p50_ms"]), s


def test_client_nodes_do_not_warn_that_they_have_no_peer(procs, tmp_path):
    start_router(procs)
    trio(procs, tmp_path, trials=50)
    assert wait_for(lambda: "session starts" in procs.log("task"), 30), procs.log("task")
    time.sleep(6.0)  # Node logs what it misses every 5 s
    for name in ("task", "agent", "tracker"):
        assert "no peer yet" not in procs.log(name), procs.log(name)
