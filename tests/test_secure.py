"""A secure table with real Zenoh sessions: `papac router` (a process) requiring mutual
TLS and applying the access control papac certs generates, and clients with and
without the right certificates.

Denials are silent, and a session's own subscriber sees its own denied put, so delivery
is always judged by a *third* session (a viewer with its own certificate), and every
"receives nothing" is paired with a legitimate publish on the same key that the viewer
*does* receive, sent after the forged one by the same session: Zenoh keeps one session's
messages in order, so once the legitimate one has arrived the forged one would have too.
A session that may publish nothing at all is closed after its forged puts, and the
legitimate publish comes from another session once the router has logged it gone
(:meth:`Secure.close_session`).
"""

from __future__ import annotations

import json
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import trustme
import zenoh
from netutil import free_tcp_port, records, wait_for

from papac_net.secure import cli as certs_cli
from papac_net.secure.certs import NodeId, cert_pem, issue, key_pem, load_ca, write_private
from papac_net.wire import contract as c
from papac_net.wire.session import ZenohConfigError, open_session

T = "t1"
NODES = [
    NodeId("demo", "ctl"),
    NodeId("task", "table"),
    NodeId("agent", "papac"),
    NodeId("tracker", "human"),
    NodeId("bridge", "papac"),
    NodeId("viewer", "web"),
    NodeId("viewer", "recorder"),
]
CONNECT_S = 10.0


class Secure:
    """A certs folder, its router running in a child process, and client sessions."""

    def __init__(self, out: Path, port: int) -> None:
        self.out, self.port = out, port
        self.sessions: list[zenoh.Session] = []
        self.router: subprocess.Popen | None = None
        self.variants = 0

    def start_router(self, config: Path | None = None) -> None:
        """``papac router`` with the generated config (or ``config``), waited for until it
        listens."""
        log = self.out.parent / "router.log"
        before = log.stat().st_size if log.exists() else 0
        with log.open("ab") as f:
            self.router = subprocess.Popen(
                [
                    sys.executable,
                    "-m",
                    "papac_net.cli",
                    "router",
                    "--zenoh-config",
                    str(config or self.out / "router-main.json5"),
                ],
                stdout=f,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
            )
        up = wait_for(lambda: "listening on" in self.router_log()[before:] or self.router.poll() is not None, 60)
        if not (up and self.router.poll() is None):
            self.stop_router()  # not left running when the test gives up on it
            pytest.fail(f"the router did not start:\n{self.router_log()[before:][-3000:]}")

    def router_log(self) -> str:
        log = self.out.parent / "router.log"
        return log.read_text(errors="replace") if log.exists() else ""

    def stop_router(self) -> None:
        if self.router is not None and self.router.poll() is None:
            self.router.send_signal(signal.SIGTERM)
            try:
                self.router.wait(10)
            except subprocess.TimeoutExpired:
                self.router.kill()
                self.router.wait()

    def config(self, cn: str, **tls: object) -> Path:
        """``cn``'s client config (``router-main``: the router's), with ``tls`` entries
        changed (None removes one), a client giving up on the router after 1.5 s instead
        of 10."""
        text = (self.out / f"{cn}.json5").read_text()
        cfg = json.loads("".join(ln for ln in text.splitlines(keepends=True) if not ln.startswith("//")))
        if cfg["mode"] == "client":
            cfg["connect"]["timeout_ms"] = 1500
        for k, v in tls.items():
            if v is None:
                cfg["transport"]["link"]["tls"].pop(k, None)
            else:
                cfg["transport"]["link"]["tls"][k] = v
        self.variants += 1
        path = self.out / f"{cn}-{self.variants}-variant.json5"
        path.write_text(json.dumps(cfg))
        return path

    def open(self, config: str | Path, connected: bool = True) -> zenoh.Session:
        s = open_session(str(self.out / f"{config}.json5") if isinstance(config, str) else str(config))
        self.sessions.append(s)
        if connected:
            assert wait_for(lambda: list(s.info.routers_zid()), CONNECT_S), f"{config} never reached the router"
        return s

    def close_session(self, s: zenoh.Session) -> None:
        """Close ``s`` and wait until the router has seen it go: the router has handled
        everything ``s`` sent before (one link's messages are handled in order), so what
        it forwarded of them is queued to the other sessions before anything sent after."""
        zid = str(s.info.zid())
        self.sessions.remove(s)
        s.close()
        assert wait_for(lambda: f"disconnected: {zid}" in self.router_log(), CONNECT_S), self.router_log()[-2000:]

    def close(self) -> None:
        for s in self.sessions:
            s.close()
        self.stop_router()


def _start(tmp_path: Path, watch, nodes: list[NodeId]) -> Secure:
    out = tmp_path / "certs"
    port = free_tcp_port()
    certs_cli.issue_all(out, nodes, T, port, [])
    sec = Secure(out, port)
    sec.start_router()
    watch.add(lambda: [("router", sec.router_log())], stop=sec.stop_router)
    return sec


@pytest.fixture
def secure(tmp_path: Path, watch) -> Iterator[Secure]:
    sec = _start(tmp_path, watch, NODES)
    try:
        yield sec
    finally:
        sec.close()


@pytest.fixture
def unbridged(tmp_path: Path, watch) -> Iterator[Secure]:
    """No motion bridge: the agent moves its own hand (hand/papac/actual is the agent's)."""
    sec = _start(tmp_path, watch, [n for n in NODES if n.role != "bridge"])
    try:
        yield sec
    finally:
        sec.close()


class Seen:
    """What a viewer's subscription received: (key, payload) in arrival order."""

    def __init__(self, session: zenoh.Session, key_expr: str) -> None:
        self.items: list[tuple[str, bytes]] = []
        self._lock = threading.Lock()
        self.sub = session.declare_subscriber(key_expr, self._on)

    def _on(self, sample: zenoh.Sample) -> None:
        with self._lock:
            self.items.append((str(sample.key_expr), sample.payload.to_bytes()))

    def has(self, key: str, payload: bytes) -> bool:
        with self._lock:
            return (key, payload) in self.items

    def payloads(self, key: str) -> list[bytes]:
        with self._lock:
            return [p for k, p in self.items if k == key]


def _warm_up(pub: zenoh.Session, key: str, seen: Seen, payload: bytes = b"warm-up") -> None:
    """Put ``payload`` on ``key`` until the viewer hears it: the subscription has reached
    the router."""
    deadline = time.monotonic() + CONNECT_S
    while not seen.has(key, payload):
        assert time.monotonic() < deadline, f"the viewer never heard {key}"
        pub.put(key, payload)
        time.sleep(0.05)


def test_a_client_without_a_certificate_or_with_another_cas_cannot_connect(secure: Secure) -> None:
    viewer = secure.open("viewer-web")
    seen = Seen(viewer, c.table_keys(T))
    tracker = secure.open("tracker-human")  # the control: the real certificate connects
    hand = c.tracker_hand_key(T, "human")
    _warm_up(tracker, hand, seen)

    # The same CN from a CA the router does not trust.
    other = trustme.CA()
    fake = other.issue_cert("tracker-human", common_name="tracker-human")
    fake.private_key_pem.write_to_path(str(secure.out / "fake.key"))
    fake.cert_chain_pems[0].write_to_path(str(secure.out / "fake.pem"))
    # Both CAs, so that this client accepts the router and the router's refusal is what is tested.
    (secure.out / "both-cas.pem").write_bytes((secure.out / "ca.pem").read_bytes() + other.cert_pem.bytes())
    intruders = {
        "no certificate": secure.config(
            "tracker-human", connect_certificate=None, connect_private_key=None, enable_mtls=False
        ),
        "another CA": secure.config("tracker-human", connect_certificate="fake.pem", connect_private_key="fake.key"),
        "another CA, trusting it too": secure.config(
            "tracker-human",
            root_ca_certificate="both-cas.pem",
            connect_certificate="fake.pem",
            connect_private_key="fake.key",
        ),
        # The right CA, but a server certificate (serverAuth only): not a client's.
        "the router's certificate": secure.config(
            "tracker-human", connect_certificate="router-main.pem", connect_private_key="router-main.key"
        ),
    }
    plain = secure.out / "plain-tcp.json5"
    plain.write_text(
        json.dumps({"mode": "client", "connect": {"endpoints": [f"tcp/127.0.0.1:{secure.port}"], "timeout_ms": 1500}})
    )
    intruders["plain TCP"] = plain
    # A client opens only once it has reached its router: each of these keeps retrying
    # (every 250 ms to 1 s) until it gives up.
    for name, cfg in intruders.items():
        try:
            secure.open(cfg, connected=False)
        except ZenohConfigError as e:
            assert "Unable to connect" in str(e), (name, e)
        else:
            pytest.fail(f"{name}: reached the router")
    # The control: the same variant with the real certificate does connect.
    secure.open(secure.config("tracker-human"))
    tracker.put(hand, b"real")
    assert wait_for(lambda: seen.has(hand, b"real"), CONNECT_S)
    time.sleep(0.3)
    assert set(seen.payloads(hand)) == {b"warm-up", b"real"}


def test_a_certificate_publishes_only_its_own_keys(secure: Secure) -> None:
    viewer = secure.open("viewer-web")
    seen = Seen(viewer, c.table_keys(T))
    s = {
        cn: secure.open(cn) for cn in ("tracker-human", "agent-papac", "bridge-papac", "viewer-recorder", "task-table")
    }
    hand, setpoint = c.tracker_hand_key(T, "human"), c.agent_setpoint_key(T, "papac")
    command, actual = c.bridge_command_key(T, "papac"), c.hand_actual_key(T, "papac")
    state = c.task_state_key(T)
    _warm_up(s["tracker-human"], hand, seen)
    _warm_up(s["agent-papac"], setpoint, seen)

    # An intruder with a certificate from the right CA but no place on the table.
    certs_cli.issue_all(secure.out, [NodeId("tracker", "intruder")], T, secure.port, [])
    intruder = secure.open("tracker-intruder")  # connects (the CA is right) ...
    forged = {
        "tracker-human": [(setpoint, b"tracker forged a setpoint"), (command, b"tracker forged a command")],
        "agent-papac": [(hand, b"agent forged a human hand"), (actual, b"agent forged the bridge's actual hand")],
        "viewer-recorder": [(state, b"recorder forged a task state"), (setpoint, b"recorder forged a setpoint")],
        "bridge-papac": [(setpoint, b"bridge forged a setpoint"), (state, b"bridge forged a task state")],
    }
    legit = {
        "tracker-human": (hand, b"real hand"),
        "agent-papac": (setpoint, b"real setpoint"),
        "viewer-recorder": (c.node_status_key(T, "viewer", "recorder"), b"real status"),
        "bridge-papac": (command, b"real command"),
    }
    for cn, puts in forged.items():
        for key, payload in puts:
            s[cn].put(key, payload)
    for key in (hand, setpoint, command, state):
        intruder.put(key, b"intruder")  # ... but may publish nothing
    # It can publish nothing to pair those with: once the router has seen it go, the
    # legitimate puts below would reach the viewer after them.
    secure.close_session(intruder)
    for cn, (key, payload) in legit.items():
        s[cn].put(key, payload)
    s["bridge-papac"].put(actual, b"real actual")
    s["task-table"].put(state, b"real state")
    for key, payload in [*legit.values(), (actual, b"real actual"), (state, b"real state")]:
        assert wait_for(lambda k=key, p=payload: seen.has(k, p), CONNECT_S), f"the viewer never heard {key}"
    heard = {p for _, p in seen.items}
    for puts in forged.values():
        for key, payload in puts:
            assert payload not in heard, f"{payload.decode()} on {key}: delivered"
    assert b"intruder" not in heard


def test_liveliness_and_the_layout_query_work_for_the_permitted_roles(secure: Secure) -> None:
    viewer = secure.open("viewer-web")
    events: list[tuple[str, str]] = []
    lock = threading.Lock()

    def on_alive(sample: zenoh.Sample) -> None:
        with lock:
            events.append((str(sample.key_expr), "del" if sample.kind == zenoh.SampleKind.DELETE else "put"))

    live_sub = viewer.liveliness().declare_subscriber(f"papac/{T}/alive/**", on_alive, history=True)
    task, agent, tracker = (secure.open(cn) for cn in ("task-table", "agent-papac", "tracker-human"))
    forged_token = tracker.liveliness().declare_token(c.alive_key(T, "agent", "second"))
    tokens = {
        "task": task.liveliness().declare_token(c.alive_key(T, "task", "table")),
        "agent": agent.liveliness().declare_token(c.alive_key(T, "agent", "papac")),
        "tracker": tracker.liveliness().declare_token(c.alive_key(T, "tracker", "human")),
    }
    want = {(c.alive_key(T, r, i), "put") for r, i in [("task", "table"), ("agent", "papac"), ("tracker", "human")]}
    assert wait_for(lambda: want <= set(events), CONNECT_S), events
    # A late subscriber with history gets the tokens already there (a liveliness query).
    late: list[str] = []
    late_sub = agent.liveliness().declare_subscriber(
        f"papac/{T}/alive/**", lambda smp: late.append(str(smp.key_expr)), history=True
    )
    assert wait_for(lambda: {k for k, _ in want} <= set(late), CONNECT_S), late
    got = {str(r.ok.key_expr) for r in viewer.liveliness().get(f"papac/{T}/alive/**", timeout=5) if r.ok}
    assert got == {k for k, _ in want}
    # A token going away is seen too.
    tokens["agent"].undeclare()
    assert wait_for(lambda: (c.alive_key(T, "agent", "papac"), "del") in events, CONNECT_S), events
    assert all("second" not in k for k, _ in events) and all("second" not in k for k in late)
    forged_token.undeclare()

    # The layout: the task answers; a tracker's queryable on the same key is never asked.
    layout = c.task_layout_key(T)
    asked: list[str] = []
    q_task = task.declare_queryable(layout, lambda q: q.reply(q.key_expr, b"the layout"))
    q_forged = tracker.declare_queryable(layout, lambda q: (asked.append("tracker"), q.reply(q.key_expr, b"forged")))
    for who in (viewer, agent):
        replies = wait_for(lambda w=who: [r.ok.payload.to_bytes() for r in w.get(layout, timeout=2) if r.ok], CONNECT_S)
        assert replies == [b"the layout"]
    assert not asked
    # A tracker may not answer queries on someone else's key either (its queryable above was never declared).
    for x in (q_task, q_forged, live_sub, late_sub):
        x.undeclare()


def test_subscribing_wider_than_the_table_is_denied_whole(secure: Secure) -> None:
    viewer = secure.open("viewer-web")
    # Apart: a session hands what arrives for one subscription to all its matching ones.
    wide = Seen(secure.open("viewer-recorder"), "papac/**")
    table = Seen(viewer, c.table_keys(T))
    tracker = secure.open("tracker-human")
    _warm_up(tracker, c.tracker_hand_key(T, "human"), table)
    tracker.put(c.tracker_hand_key(T, "human"), b"after")
    assert wait_for(lambda: table.has(c.tracker_hand_key(T, "human"), b"after"), CONNECT_S)
    time.sleep(0.3)
    assert wide.items == []


def test_ca_rotation_both_cas_trusted_during_the_switch(tmp_path: Path, watch) -> None:
    port = free_tcp_port()
    out = tmp_path / "certs"
    certs_cli.issue_all(out, NODES, T, port, [])
    old = tmp_path / "old"
    shutil.copytree(out, old)  # what the nodes run with before the rotation
    certs_cli.issue_all(out, [NodeId("agent", "papac")], T, port, [], new_ca=True)
    # Step one of the switch: every node gets the new ca.pem (both CAs), keeping its
    # old certificate; the router runs its new certificate and trusts both.
    for cn in ("tracker-human", "viewer-web"):
        for ext in ("pem", "key", "json5"):
            shutil.copy2(old / f"{cn}.{ext}", out / f"{cn}.{ext}")
    sec = Secure(out, port)
    sec.start_router()
    watch.add(lambda: [("router", sec.router_log())], stop=sec.stop_router)
    try:
        viewer = sec.open("viewer-web")  # old certificate, new trust
        seen = Seen(viewer, c.table_keys(T))
        agent = sec.open("agent-papac")  # new certificate
        _warm_up(agent, c.agent_setpoint_key(T, "papac"), seen)
        sec.open("tracker-human")
        # A node still trusting only the old CA refuses the router's new certificate:
        # that is why ca.pem goes out to every node first.
        stale = sec.config("tracker-human", root_ca_certificate=str(old / "ca.pem"))
        with pytest.raises(ZenohConfigError, match="Unable to connect"):
            sec.open(stale, connected=False)
    finally:
        sec.close()


def test_clients_rejoin_a_restarted_router(secure: Secure) -> None:
    viewer = secure.open("viewer-web")
    seen = Seen(viewer, c.table_keys(T))
    tracker = secure.open("tracker-human")
    hand = c.tracker_hand_key(T, "human")
    _warm_up(tracker, hand, seen)
    secure.stop_router()
    assert wait_for(lambda: not list(tracker.info.routers_zid()), CONNECT_S)
    secure.start_router()
    assert wait_for(lambda: list(tracker.info.routers_zid()) and list(viewer.info.routers_zid()), CONNECT_S)
    # Subscriptions are declared again on the new link: the viewer hears the tracker again.
    deadline = time.monotonic() + CONNECT_S
    while not seen.has(hand, b"after the restart"):
        assert time.monotonic() < deadline, "the viewer never heard the tracker after the router came back"
        tracker.put(hand, b"after the restart")
        time.sleep(0.05)


def test_real_nodes_on_a_secure_table_and_papac_ctl_by_certificate(unbridged: Secure, watch) -> None:
    """task, agent and tracker bridge as processes with their own configs; the
    experimenter's certificate pauses the task, a tracker's cannot."""
    secure = unbridged
    procs: dict[str, subprocess.Popen] = {}
    logs = secure.out.parent

    def start(name: str, cn: str, *argv: str) -> None:
        with (logs / f"{name}.log").open("ab") as f:
            procs[name] = subprocess.Popen(
                [
                    sys.executable,
                    "-m",
                    "papac_net.cli",
                    *argv,
                    "--table",
                    T,
                    "--zenoh-config",
                    str(secure.out / f"{cn}.json5"),
                ],
                stdout=f,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
            )

    def stop() -> None:
        for p in procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in procs.values():
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()

    watch.add(lambda: [(n, (logs / f"{n}.log").read_text(errors="replace")) for n in procs], stop=stop)
    rec = logs / "trials.jsonl"
    start("task", "task-table", "task", "--trials", "30", "--records", str(rec), "--agent", "papac", "--actor", "human")
    start("agent", "agent-papac", "agent", "--id", "papac", "--actor", "human")
    start("tracker", "tracker-human", "tracker-bridge", "--source", "sim", "--actor", "human", "--agent", "papac")
    assert wait_for(lambda: records(rec), 60), (logs / "task.log").read_text()[-3000:]

    def ctl(cn: str, command: str, timeout: str) -> subprocess.CompletedProcess:
        argv = [sys.executable, "-m", "papac_net.cli", "ctl", command, "--table", T, "--timeout", timeout]
        argv += ["--zenoh-config", str(secure.out / f"{cn}.json5")]
        return subprocess.run(argv, capture_output=True, text=True, timeout=60)

    forged = ctl("tracker-human", "abort", "3")
    assert forged.returncode == 1 and "no acknowledgement" in forged.stdout, forged
    assert "abort" not in (logs / "task.log").read_text()
    assert procs["task"].poll() is None
    pause = ctl("demo-ctl", "pause", "20")
    assert pause.returncode == 0 and pause.stdout.startswith("paused"), pause


def test_a_renewed_certificate_shuts_the_old_one_out_once_the_router_restarts(secure: Secure) -> None:
    viewer = secure.open("viewer-web")
    seen = Seen(viewer, c.table_keys(T))
    hand = c.tracker_hand_key(T, "human")
    for ext in ("pem", "key"):  # the copy a thief made of the tracker's certificate and key
        shutil.copy2(secure.out / f"tracker-human.{ext}", secure.out / f"stolen.{ext}")
    stolen = secure.config("tracker-human", connect_certificate="stolen.pem", connect_private_key="stolen.key")
    thief = secure.open(stolen)
    _warm_up(thief, hand, seen)  # before the renewal the copy is the tracker
    secure.close_session(thief)

    certs_cli.issue_all(secure.out, [NodeId("tracker", "human")], T, secure.port, [])
    assert json.loads((secure.out / "nodes.json").read_text())["generations"]["tracker:human"] == 2
    secure.stop_router()
    secure.start_router()
    tracker = secure.open("tracker-human")  # the renewed certificate
    _warm_up(tracker, hand, seen, b"renewed warm-up")  # and the viewer's subscription is back
    thief = secure.open(stolen)  # the old certificate still connects (the CA signed it) ...
    thief.put(hand, b"stolen key")  # ... but has no rights left
    thief.put(c.node_status_key(T, "tracker", "human"), b"stolen key")
    secure.close_session(thief)
    tracker.put(hand, b"renewed key")
    assert wait_for(lambda: seen.has(hand, b"renewed key"), CONNECT_S)
    assert b"stolen key" not in {p for _, p in seen.items}


def test_a_client_refuses_a_router_whose_certificate_does_not_fit(secure: Secure) -> None:
    """A router of the right CA is refused if its certificate does not name the host the
    client dialled, or is a node's (a client certificate); the generated one is accepted."""
    ca_key, ca_cert = load_ca(secure.out)
    wrong = {
        "another host": issue(ca_key, ca_cert, "router-main.9", hosts=["192.0.2.99"], server=True),
        "a client certificate for this host": issue(
            ca_key, ca_cert, "router-main.9", hosts=["127.0.0.1", "localhost"], server=False
        ),
    }
    for name, (key, cert) in wrong.items():
        stem = name.replace(" ", "-")
        write_private(secure.out / f"{stem}.key", key_pem(key))
        (secure.out / f"{stem}.pem").write_bytes(cert_pem(cert))
    routers = {name: (f"{name.replace(' ', '-')}.pem", f"{name.replace(' ', '-')}.key") for name in wrong}
    routers["a node's certificate"] = ("tracker-human.pem", "tracker-human.key")
    secure.stop_router()
    for name, (pem, key) in routers.items():
        secure.start_router(secure.config("router-main", listen_certificate=pem, listen_private_key=key))
        with pytest.raises(ZenohConfigError, match="Unable to connect"):
            secure.open(secure.config("viewer-web"), connected=False)
        assert secure.router.poll() is None, (name, secure.router_log()[-2000:])  # refused, not gone
        secure.stop_router()
    # The control: the same client config and the router's own certificate.
    secure.start_router(secure.config("router-main"))
    secure.open(secure.config("viewer-web"))
