"""Real Zenoh sessions on loopback: config safety, pub/sub, liveliness, queries, discovery.

Every session listens and connects on 127.0.0.1 with ports the OS says are free;
multicast scouting is off in all of them (that is what the first tests check).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import zenoh
from netutil import endpoint, free_tcp_port, wait_for

from papac_net.wire import codec
from papac_net.wire import contract as c
from papac_net.wire import session as ws
from papac_net.wire.codec import Inbox, Outbox, decode, encode

TABLE = "ztest"


# ---------------------------------------------------------------------------
# Configuration: multicast is off everywhere, loopback by default.


def test_default_and_shipped_configs_have_multicast_off_and_loopback_endpoints():
    for cfg in (ws.build_config(), ws.build_config(ws.PEER_CONFIG), ws.build_config(ws.LISTEN_CONFIG)):
        assert json.loads(cfg.get_json("scouting/multicast/enabled")) is False
        assert json.loads(cfg.get_json("scouting/multicast/listen")) is False
        assert json.loads(cfg.get_json("mode")) == "peer"
        for key in ("listen/endpoints", "connect/endpoints"):
            for ep in json.loads(cfg.get_json(key)):
                assert ep.startswith("tcp/127.0.0.1:"), ep
    assert json.loads(ws.build_config().get_json("connect/endpoints")) == [ws.TASK_ENDPOINT]
    assert json.loads(ws.build_config(ws.LISTEN_CONFIG).get_json("listen/endpoints")) == [ws.TASK_ENDPOINT]


def test_shipped_peer_file_equals_the_built_in_defaults():
    peer, listen = zenoh.Config.from_file(str(ws.PEER_CONFIG)), zenoh.Config.from_file(str(ws.LISTEN_CONFIG))
    for key, value in ws.DEFAULTS.items():
        assert json.loads(peer.get_json(key)) == value, key
        if not key.endswith("/endpoints"):
            assert json.loads(listen.get_json(key)) == value, key
    assert json.loads(listen.get_json("connect/endpoints")) == []


def test_a_file_that_enables_multicast_is_refused(tmp_path):
    bad = tmp_path / "mc.json5"
    bad.write_text('{ mode: "peer", scouting: { multicast: { enabled: true } } }')
    with pytest.raises(ws.ZenohConfigError, match="scouting/multicast/enabled"):
        ws.build_config(bad)
    with pytest.raises(ws.ZenohConfigError, match="scouting/multicast/enabled"):
        ws.open_session(str(bad))


def test_a_file_that_is_silent_gets_papac_defaults_not_zenohs(tmp_path):
    quiet = tmp_path / "quiet.json5"
    quiet.write_text("{ transport: { link: { tx: { lease: 3000 } } } }")
    cfg = ws.build_config(quiet)
    assert json.loads(cfg.get_json("scouting/multicast/enabled")) is False
    assert json.loads(cfg.get_json("mode")) == "peer"
    assert json.loads(cfg.get_json("listen/endpoints")) == [ws.EPHEMERAL_ENDPOINT]  # not tcp/[::]:0
    assert json.loads(cfg.get_json("transport/link/tx/lease")) == 3000


def test_overrides_replace_endpoints_and_self_connect_is_dropped():
    cfg = ws.build_config(listen=[ws.TASK_ENDPOINT])
    assert json.loads(cfg.get_json("connect/endpoints")) == []
    cfg = ws.build_config(connect=["tcp/127.0.0.1:9", "tcp/127.0.0.1:10"], listen=["tcp/127.0.0.1:11"])
    assert json.loads(cfg.get_json("connect/endpoints")) == ["tcp/127.0.0.1:9", "tcp/127.0.0.1:10"]
    with pytest.raises(ws.ZenohConfigError, match="--connect"):
        ws.build_config(connect=["not-an-endpoint"])


def _cli(args: list[str]) -> subprocess.CompletedProcess[str]:
    code = (
        "import argparse, sys\n"
        "from papac_net.wire.session import add_zenoh_args, session_from_args\n"
        "p = argparse.ArgumentParser(prog='node')\n"
        "add_zenoh_args(p)\n"
        "s = session_from_args(p.parse_args(sys.argv[1:]))\n"
        "print('opened'); s.close()\n"
    )
    return subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=20)


def test_cli_errors_are_one_line_not_tracebacks(tmp_path, watch):
    bad = tmp_path / "bad.json5"
    bad.write_text("{ mode: 'peer', scouting: { multicast: { enabled: tru } }")
    mc = tmp_path / "mc.json5"
    mc.write_text("{ scouting: { multicast: { enabled: true } } }")
    for args, needle in (
        [["--zenoh-config", str(tmp_path / "missing.json5")], "no such file"],
        [["--zenoh-config", str(bad)], "cannot parse"],
        [["--zenoh-config", str(mc)], "scouting/multicast/enabled"],
        [["--connect", "garbage"], "Endpoints must be of the form"],
    ):
        r = _cli(args)
        watch.add_text(f"cli {args}", r.stdout + r.stderr)
        assert r.returncode != 0 and "Traceback" not in r.stderr, r.stderr
        assert needle in r.stderr and r.stderr.startswith("error: "), r.stderr
    r = _cli(["--table", "a/b"])
    assert r.returncode == 2 and "Traceback" not in r.stderr and "table must match" in r.stderr
    port = free_tcp_port()
    r = _cli(["--listen", endpoint(port), "--table", "t1"])
    watch.add_text("cli --listen", r.stdout + r.stderr)
    assert r.returncode == 0 and "opened" in r.stdout, r.stderr


def test_add_zenoh_args_defaults():
    p = argparse.ArgumentParser()
    ws.add_zenoh_args(p)
    a = p.parse_args([])
    assert (a.zenoh_config, a.connect, a.listen, a.table) == (None, None, None, "default")
    a = p.parse_args(
        [
            "--connect",
            "tcp/127.0.0.1:1",
            "--connect",
            "tcp/127.0.0.1:2",
            "--listen",
            "tcp/127.0.0.1:3",
            "--table",
            "t_2",
        ]
    )
    assert a.connect == ["tcp/127.0.0.1:1", "tcp/127.0.0.1:2"] and a.listen == ["tcp/127.0.0.1:3"]


def test_port_in_use_is_a_clear_error(sessions):
    port = free_tcp_port()
    sessions(listen=[endpoint(port)], connect=[])
    with pytest.raises(ws.ZenohConfigError, match="Address already in use"):
        ws.open_session(listen=[endpoint(port)], connect=[])


def _udp_inodes_of_this_process() -> set[str]:
    mine = set()
    for fd in os.listdir("/proc/self/fd"):
        try:
            target = os.readlink(f"/proc/self/fd/{fd}")
        except OSError:
            continue
        if target.startswith("socket:["):
            mine.add(target[8:-1])
    udp = set()
    for table in ("/proc/net/udp", "/proc/net/udp6"):
        if os.path.exists(table):
            for line in Path(table).read_text().splitlines()[1:]:
                udp.add(line.split()[9])
    return mine & udp


@pytest.mark.skipif(not os.path.exists("/proc/net/udp"), reason="needs Linux /proc")
def test_sessions_open_no_udp_socket(sessions):
    before = _udp_inodes_of_this_process()
    port = free_tcp_port()
    a = sessions(listen=[endpoint(port)], connect=[])
    b = sessions(connect=[endpoint(port)])
    assert wait_for(lambda: b.info.peers_zid(), 2)
    time.sleep(0.3)  # let any scouting task start, were there one
    assert _udp_inodes_of_this_process() - before == set()
    for s in (a, b):
        for link in s.info.links():
            assert "127.0.0.1" in str(link.src) and "127.0.0.1" in str(link.dst), link


# ---------------------------------------------------------------------------
# Pub/sub, queries, liveliness.


def _pair(sessions) -> tuple[zenoh.Session, zenoh.Session]:
    port = free_tcp_port()
    task = sessions(listen=[endpoint(port)], connect=[])
    other = sessions(connect=[endpoint(port)])
    assert wait_for(lambda: other.info.peers_zid(), 3), "no connection"
    return task, other


def _publish_until(put: Callable[[], None], done: Callable[[], Any], timeout: float = 5.0) -> Any:
    """Publish repeatedly until ``done()``: the subscription may take a moment to reach us."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        put()
        value = wait_for(done, 0.05, 0.005)
        if value:
            return value
    return done()


def test_pubsub_of_a_tracker_sample(sessions):
    a, b = _pair(sessions)
    key = c.tracker_hand_key(TABLE, "human")
    got: list[tuple[str, dict]] = []
    inbox = Inbox()
    sub = a.declare_subscriber(
        c.key_pattern(c.Kind.TRACKER_HAND, TABLE), inbox.callback("tracker_hand", lambda k, m: got.append((k, m)))
    )
    pub = b.declare_publisher(key)
    out = Outbox("tracker_hand", pub.put)
    assert _publish_until(lambda: out.send(p=[0.1, 0.2, 0.3], vel=[0, 0, 0]), lambda: got)
    key_got, msg = got[0]
    assert key_got == key and msg.p == (0.1, 0.2, 0.3) and msg.v == 1
    pub.put(b"garbage")  # a bad payload is counted, not delivered
    assert wait_for(lambda: inbox.rejected_counts().get(key) == 1, 2)
    assert all(m.p == (0.1, 0.2, 0.3) for _, m in got)
    sub.undeclare()


def test_queryable_round_trip_of_the_layout(sessions):
    a, b = _pair(sessions)
    key = c.task_layout_key(TABLE)
    layout = {"table": {"length": 1.65, "width": 0.836}, "targets": [[0.6, 0.0836 * (i + 1)] for i in range(5)]}
    seq = iter(range(1000))

    def reply(query: zenoh.Query) -> None:
        query.reply(key, encode("task_layout", seq=next(seq), **layout))

    q = a.declare_queryable(key, reply)

    def ask() -> dict | None:
        for r in b.get(key, timeout=1.0):
            if r.ok is not None:
                return decode("task_layout", r.ok.payload)
        return None

    msg = wait_for(ask, 5, 0.1)
    assert msg is not None and msg.content["table"] == layout["table"] and msg.content["targets"] == layout["targets"]
    q.undeclare()


def test_liveliness_token_appears_and_disappears(sessions):
    a, b = _pair(sessions)
    events: list[tuple[str, str]] = []
    sub = a.liveliness().declare_subscriber(
        c.key_pattern(c.Kind.ALIVE, TABLE), lambda s: events.append((str(s.kind), str(s.key_expr))), history=True
    )
    key = c.alive_key(TABLE, "agent", "papac")
    token = b.liveliness().declare_token(key)
    assert wait_for(lambda: ("SampleKind.PUT", key) in events, 3)
    replies = [
        str(r.ok.key_expr)
        for r in a.liveliness().get(c.key_pattern(c.Kind.ALIVE, TABLE), timeout=1.0)
        if r.ok is not None
    ]
    assert replies == [key]
    token.undeclare()
    assert wait_for(lambda: ("SampleKind.DELETE", key) in events, 3)
    sub.undeclare()


CHILD_HEADER = """
    import sys, time
    from papac_net.wire import contract as c
    from papac_net.wire.codec import Outbox
    from papac_net.wire.session import open_session
"""


def _token_child(ep: str, key: str, publish_key: str | None = None) -> str:
    return (
        CHILD_HEADER
        + f"""
    s = open_session(connect=[{ep!r}])
    tok = s.liveliness().declare_token({key!r})
    print('ready', flush=True)
    if {publish_key!r} is None:
        sys.stdin.readline()
    else:
        out = Outbox('agent_setpoint', s.declare_publisher({publish_key!r}).put)
        while True:
            out.send(p=[0.1, 0.2, 0.3], vel=[0.0, 0.0, 0.0], src_seq=-1)
            time.sleep(0.01)
    """
    )


def _watch_liveliness(sess: zenoh.Session, pattern: str):
    events: list[tuple[float, str, str]] = []
    sub = sess.liveliness().declare_subscriber(
        pattern, lambda s: events.append((time.monotonic(), str(s.kind), str(s.key_expr))), history=True
    )
    return sub, events


def _last(events: list, kind: str, key: str) -> float | None:
    hits = [t for t, k, ke in events if k == kind and ke == key]
    return hits[-1] if hits else None


def test_liveliness_lost_when_the_holder_is_sigkilled(sessions, children):
    port = free_tcp_port()
    task = sessions(listen=[endpoint(port)], connect=[])
    key = c.alive_key(TABLE, "agent", "victim")
    sub, events = _watch_liveliness(task, c.key_pattern(c.Kind.ALIVE, TABLE))
    ch = children(_token_child(endpoint(port), key))
    ch.expect("ready", 10)
    assert wait_for(lambda: _last(events, "SampleKind.PUT", key), 3)
    t_kill = time.monotonic()
    ch.kill(signal.SIGKILL)
    assert wait_for(lambda: _last(events, "SampleKind.DELETE", key), 3), "DELETE never seen"
    lost_after = _last(events, "SampleKind.DELETE", key) - t_kill
    print(f"\nliveliness DELETE {lost_after * 1000:.1f} ms after SIGKILL")
    # The kernel closes a killed process's sockets, so this is immediate, not the lease.
    assert lost_after < 1.0
    sub.undeclare()


def test_liveliness_lost_when_the_holder_hangs(sessions, children):
    """A stopped (not dead) process keeps its sockets open: only the 2 s lease catches it."""
    port = free_tcp_port()
    task = sessions(listen=[endpoint(port)], connect=[])
    key = c.alive_key(TABLE, "agent", "frozen")
    sub, events = _watch_liveliness(task, c.key_pattern(c.Kind.ALIVE, TABLE))
    ch = children(_token_child(endpoint(port), key))
    ch.expect("ready", 10)
    assert wait_for(lambda: _last(events, "SampleKind.PUT", key), 3)
    t_stop = time.monotonic()
    ch.kill(signal.SIGSTOP)
    lease_s = ws.DEFAULTS["transport/link/tx/lease"] / 1000
    assert wait_for(lambda: _last(events, "SampleKind.DELETE", key), lease_s + 2), "DELETE never seen"
    lost_after = _last(events, "SampleKind.DELETE", key) - t_stop
    print(f"\nliveliness DELETE {lost_after * 1000:.0f} ms after SIGSTOP (lease {lease_s:g} s)")
    assert lease_s * 0.5 < lost_after < lease_s + 1.5
    sub.undeclare()


def test_subprocess_publisher(sessions, children):
    port = free_tcp_port()
    task = sessions(listen=[endpoint(port)], connect=[])
    key = c.tracker_hand_key(TABLE, "sub")
    got: list[dict] = []
    inbox = Inbox()
    sub = task.declare_subscriber(key, inbox.callback("tracker_hand", lambda k, m: got.append(m)))
    ch = children(
        CHILD_HEADER
        + f"""
    s = open_session(connect=[{endpoint(port)!r}])
    out = Outbox('tracker_hand', s.declare_publisher({key!r}).put)
    print('ready', flush=True)
    for i in range(100000):
        out.send(p=[0.01 * (i % 100), 0.4, 0.02])
        time.sleep(0.005)
    """
    )
    ch.expect("ready", 10)
    assert wait_for(lambda: len(got) >= 50, 5), f"only {len(got)} samples"
    seqs = [m.seq for m in got]
    assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)  # in order, no duplicates
    assert inbox.rejected_counts() == {}
    sub.undeclare()


# ---------------------------------------------------------------------------
# Discovery and restarts.


def test_two_peers_of_one_listener_meet_directly_and_survive_its_restart(sessions):
    port = free_tcp_port()
    task = sessions(listen=[endpoint(port)], connect=[])
    b = sessions(connect=[endpoint(port)])
    cc = sessions(connect=[endpoint(port)])
    # Gossip over the TCP links tells b and c each other's loopback listeners.
    assert wait_for(lambda: str(cc.zid()) in {str(z) for z in b.info.peers_zid()}, 5), "b and c never met"
    key = c.tracker_hand_key(TABLE, "human")
    got: list[dict] = []
    sub = cc.declare_subscriber(key, Inbox().callback("tracker_hand", lambda k, m: got.append(m)))
    pub = b.declare_publisher(key)
    out = Outbox("tracker_hand", pub.put)
    assert _publish_until(lambda: out.send(p=[0, 0.1, 0]), lambda: got)

    task.close()  # the well-known listener goes away; b -> c must not care
    n = len(got)
    assert _publish_until(lambda: out.send(p=[0, 0.2, 0]), lambda: len(got) > n, 3), "b->c died with the listener"

    task2 = sessions(listen=[endpoint(port)], connect=[])  # restart on the same port
    t0 = time.monotonic()
    assert wait_for(lambda: len(task2.info.peers_zid()) == 2, 5), "peers did not reconnect"
    print(f"\npeers reconnected to the restarted listener in {time.monotonic() - t0:.2f} s")
    got2: list[dict] = []
    sub2 = task2.declare_subscriber(key, Inbox().callback("tracker_hand", lambda k, m: got2.append(m)))
    assert _publish_until(lambda: out.send(p=[0, 0.3, 0]), lambda: got2, 3)
    sub.undeclare()
    sub2.undeclare()


def test_peers_started_before_the_listener_join_when_it_comes_up(sessions):
    port = free_tcp_port()
    t0 = time.monotonic()
    b = sessions(connect=[endpoint(port)])  # nobody listens yet: open() must not fail or block
    cc = sessions(connect=[endpoint(port)])
    assert time.monotonic() - t0 < 2.0
    task = sessions(listen=[endpoint(port)], connect=[])
    t_up = time.monotonic()
    assert wait_for(lambda: len(task.info.peers_zid()) == 2, 4), "retrying peers never connected"
    joined = time.monotonic() - t_up
    assert wait_for(lambda: str(cc.zid()) in {str(z) for z in b.info.peers_zid()}, 4), "b and c never met"
    print(f"\nearly peers joined the late listener within {joined:.2f} s")
    assert joined < 2.0  # retry period is at most 1 s


def test_agent_sigkilled_and_restarted_is_seen_again(sessions, children):
    port = free_tcp_port()
    sessions(listen=[endpoint(port)], connect=[])  # the task node's listener (kept by the fixture)
    observer = sessions(connect=[endpoint(port)])  # e.g. the motion bridge
    alive = c.alive_key(TABLE, "agent", "papac")
    setpoint = c.agent_setpoint_key(TABLE, "papac")
    sub_l, events = _watch_liveliness(observer, c.key_pattern(c.Kind.ALIVE, TABLE))
    got: list[dict] = []
    sub = observer.declare_subscriber(setpoint, Inbox().callback("agent_setpoint", lambda k, m: got.append(m)))

    killed_at = -1.0
    for life in range(2):
        n = len(got)
        ch = children(_token_child(endpoint(port), alive, setpoint))
        ch.expect("ready", 10)
        assert wait_for(lambda n=n: len(got) > n + 5, 5), f"life {life}: no setpoints"
        put_at = _last(events, "SampleKind.PUT", alive)
        assert put_at is not None and (life == 0 or put_at > killed_at), f"life {life}: no token"
        killed_at = time.monotonic()
        ch.kill(signal.SIGKILL)
        assert wait_for(lambda k=killed_at: (_last(events, "SampleKind.DELETE", alive) or 0) > k, 3)
        ch.close()
    assert got[-1].seq < got[0].seq + 10_000  # each life starts its seq again; receivers accept that
    sub.undeclare()
    sub_l.undeclare()


def test_listener_sigkilled_and_restarted(sessions, children):
    port = free_tcp_port()
    listener_code = (
        CHILD_HEADER
        + f"""
    from papac_net.wire.codec import Inbox
    s = open_session(listen=[{endpoint(port)!r}], connect=[])
    inbox = Inbox()
    sub = s.declare_subscriber({c.tracker_hand_key(TABLE, "human")!r},
                               inbox.callback('tracker_hand', lambda k, m: print('got', m.seq, flush=True)))
    print('ready', flush=True)
    sys.stdin.readline()
    """
    )
    first = children(listener_code)
    first.expect("ready", 10)
    b = sessions(connect=[endpoint(port)])
    cc = sessions(connect=[endpoint(port)])
    assert wait_for(lambda: str(cc.zid()) in {str(z) for z in b.info.peers_zid()}, 5)
    key = c.tracker_hand_key(TABLE, "human")
    got: list[dict] = []
    sub = cc.declare_subscriber(key, Inbox().callback("tracker_hand", lambda k, m: got.append(m)))
    pub = b.declare_publisher(key)
    out = Outbox("tracker_hand", pub.put)
    heard: list[str] = []
    assert _publish_until(lambda: out.send(p=[0, 0, 0]), lambda: got and first.lines.qsize())

    first.kill(signal.SIGKILL)
    first.close()
    n = len(got)
    assert _publish_until(lambda: out.send(p=[0, 0, 0]), lambda: len(got) > n, 3)

    second = children(listener_code)  # same port, right away
    second.expect("ready", 10)
    t0 = time.monotonic()

    def second_heard() -> bool:
        while not second.lines.empty():
            heard.append(second.lines.get())
        return any(line.startswith("got") for line in heard)

    assert _publish_until(lambda: out.send(p=[0, 0, 0]), second_heard, 5), "restarted listener never heard b"
    print(f"\nrestarted listener heard b {time.monotonic() - t0:.2f} s after it was up")
    sub.undeclare()


def test_a_process_exiting_with_sessions_and_callbacks_open_does_not_hang(watch):
    # zenoh-python keeps a non-daemon thread for Python callbacks; without the exit
    # hook in session.py this child never exits.
    port = free_tcp_port()
    code = (
        CHILD_HEADER
        + f"""
    a = open_session(listen=[{endpoint(port)!r}], connect=[])
    b = open_session(connect=[{endpoint(port)!r}])
    sub = a.declare_subscriber('papac/x/**', lambda s: None)
    b.put('papac/x/y', b'1')
    time.sleep(0.2)
    print('exiting', flush=True)
    """
    )
    t0 = time.monotonic()
    r = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, timeout=10)
    watch.add_text("exiting child", r.stdout + r.stderr)
    assert r.returncode == 0 and "exiting" in r.stdout, r.stderr
    assert time.monotonic() - t0 < 8


def test_non_loopback_endpoints_are_warned_about(caplog):
    caplog.set_level("WARNING", logger="papac_net.wire.session")
    ws.build_config(connect=["tcp/192.0.2.1:7447"])  # built, never opened
    assert any("not loopback" in r.getMessage() for r in caplog.records)
    caplog.clear()
    ws.build_config(connect=["tcp/localhost:7447", "tcp/[::1]:7447"], listen=["tcp/127.0.0.2:0"])
    assert not caplog.records


def test_codec_module_does_not_import_zenoh(watch):
    # Pure users (tests, tools) should not pay for, or depend on, zenoh.
    r = subprocess.run(
        [sys.executable, "-c", "import sys, papac_net.wire, papac_net.wire.codec; print('zenoh' in sys.modules)"],
        capture_output=True,
        text=True,
        timeout=20,
    )
    watch.add_text("import check", r.stdout + r.stderr)
    assert r.stdout.strip() == "False", r.stderr
    assert codec.log.name == "papac_net.wire"
