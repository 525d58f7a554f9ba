"""Faults in the router topology, with real processes on loopback.

- The router killed with SIGKILL mid-session and started again on its port: the
  clients rejoin it and the session completes, every trial recorded exactly once.
- The link between the motion bridge and the router cut and restored by a TCP relay
  written here: the bridge stops (the watchdog) within its stopping time plus the
  watchdog period, holds the hand while only setpoints, or only human samples, are
  fresh again, resumes once both are, and the session completes, every trial recorded
  once.

The bridge is the one node not run as a client: it is a peer (connecting to the router
through the relay) that also listens on loopback, so that an observer session on the
bridge's side of the relay can read its ``bridge/<id>/state`` and ``bridge/<id>/command``
while the link is cut.  Gossip is off in both, so neither ever learns the router's own
address and goes round the relay.
"""

from __future__ import annotations

import json
import math
import signal
import socket
import threading
import time
from pathlib import Path
from typing import Any

from netutil import endpoint, free_tcp_port, records, wait_for
from routerutil import start_client, start_router, trio, wait_exit

from bridges.motion.config import MotionConfig
from bridges.motion.stopping import stopping_bound
from papac_net.task import journal as jr
from papac_net.wire import contract as c
from papac_net.wire.codec import decode

#: The bridge publishes its state every 20 ms (bridges/motion/node.py).
STATE_PERIOD_S = 0.02
#: What a loaded two-core machine may add to a deadline: the bridge's 1 kHz loop, the
#: publication and the observer's callback all share it with the other nodes.
SLACK_S = 0.05
STOP_MODES = ("watchdog_stop", "protective_stop")
MOVING_MODES = ("tracking", "slowed")


def _session_recorded_once(rec: Path, trials: int) -> None:
    """Every trial of the session recorded exactly once, all completed, and the end marker."""
    rs = records(rec)
    assert [r["trial"] for r in rs] == list(range(trials)), "a trial record was lost or duplicated"
    assert all(r["completed"] for r in rs), [r["trial"] for r in rs if not r["completed"]]
    journal = jr.parse(rec.read_text())
    assert journal.completed() == trials and journal.truncated is None, journal
    assert journal.end is not None and journal.end["reason"] == "completed", journal.end


# ---------------------------------------------------------------------------
# (a) The router killed and restarted.


def test_router_sigkilled_and_restarted_mid_session_the_session_completes(procs, tmp_path):
    trials = 6
    start_router(procs)
    rec = trio(procs, tmp_path, trials=trials, seed=5)
    assert wait_for(lambda: len(records(rec)) >= 2, 90), procs.log("task")[-3000:]
    time.sleep(1.2)  # mid-trial
    procs.procs["router"].send_signal(signal.SIGKILL)
    procs.procs["router"].wait(5)
    # Longer than the task's hand staleness (0.5 s) and the session lease (2 s).
    time.sleep(3.0)
    for name in ("task", "agent", "tracker"):
        assert procs.alive(name), f"{name} died with the router: {procs.log(name)[-2000:]}"
    t_back = time.monotonic()
    start_router(procs, name="router2")
    assert wait_for(lambda: procs.log("router2").count("connected: ") >= 3, 10), procs.log("router2")
    rejoin_s = time.monotonic() - t_back
    assert wait_exit(procs.procs["task"], 120) == 0, procs.log("task")[-3000:]
    _session_recorded_once(rec, trials)
    for name in ("agent", "tracker", "router2"):
        assert procs.alive(name), f"{name} died: {procs.log(name)[-2000:]}"
    print(f"\nrouter restart: all three clients back {rejoin_s:.2f} s after the new router started")


# ---------------------------------------------------------------------------
# (b) The bridge's link cut and restored.


class Relay:
    """A TCP relay on loopback: accepts on ``port`` and pipes each connection to
    ``target``.  :meth:`cut` drops every connection and closes the listener (a new
    connection is refused); :meth:`resume` listens again on the same port."""

    def __init__(self, target: int, port: int | None = None) -> None:
        self.target = target
        self.port = port or free_tcp_port()
        self._lock = threading.Lock()
        self._conns: list[socket.socket] = []
        self._server: socket.socket | None = None
        self.accepted = 0
        self.resume()

    @property
    def endpoint(self) -> str:
        return endpoint(self.port)

    def resume(self) -> None:
        srv = socket.socket()
        srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        srv.bind(("127.0.0.1", self.port))
        srv.listen(16)
        self._server = srv
        threading.Thread(target=self._accept, args=(srv,), daemon=True).start()

    def _accept(self, srv: socket.socket) -> None:
        while True:
            try:
                a, _ = srv.accept()
            except OSError:
                return  # cut: the listener was closed
            try:
                b = socket.create_connection(("127.0.0.1", self.target), timeout=2)
            except OSError:
                a.close()
                continue
            b.settimeout(None)
            with self._lock:
                self._conns += [a, b]
                self.accepted += 1
            for src, dst in ((a, b), (b, a)):
                threading.Thread(target=self._pipe, args=(src, dst), daemon=True).start()

    def _pipe(self, src: socket.socket, dst: socket.socket) -> None:
        try:
            while data := src.recv(65536):
                dst.sendall(data)
        except OSError:
            pass
        for s in (src, dst):
            self._close(s)

    @staticmethod
    def _close(s: socket.socket) -> None:
        try:
            s.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass
        s.close()

    def cut(self) -> None:
        with self._lock:
            srv, self._server = self._server, None
            conns, self._conns = self._conns, []
        if srv is not None:
            # shutdown() first: close() alone does not wake the thread blocked in
            # accept(), and that accept would still take a new connection.
            self._close(srv)
        for s in conns:
            self._close(s)

    close = cut


def _peer_config(path: Path, connect: list[str], listen: list[str]) -> Path:
    """A peer's zenoh file: multicast and gossip off (so the relay is the only way to
    the router), 2 s lease, fast reconnection."""
    path.write_text(
        json.dumps(
            {
                "mode": "peer",
                "connect": {
                    "endpoints": connect,
                    "exit_on_failure": False,
                    "retry": {"period_init_ms": 250, "period_max_ms": 1000, "period_increase_factor": 2},
                },
                "listen": {"endpoints": listen, "exit_on_failure": True},
                "scouting": {"multicast": {"enabled": False, "listen": False}, "gossip": {"enabled": False}},
                "transport": {"link": {"tx": {"lease": 2000, "keep_alive": 4}}},
            }
        )
    )
    return path


class BridgeWatch:
    """The bridge's state and commands as an observer on its side of the relay hears
    them: (stamp t, the bridge's wall clock s, message), in arrival order."""

    def __init__(self, session: Any, table: str, me: str = "papac") -> None:
        self.states: list[tuple[float, Any]] = []
        self.commands: list[tuple[float, Any]] = []
        self._subs = [
            session.declare_subscriber(c.bridge_state_key(table, me), self._on(c.Kind.BRIDGE_STATE, self.states)),
            session.declare_subscriber(c.bridge_command_key(table, me), self._on(c.Kind.BRIDGE_COMMAND, self.commands)),
        ]

    @staticmethod
    def _on(kind: c.Kind, out: list) -> Any:
        def cb(sample: Any) -> None:
            msg = decode(kind, sample.payload.to_bytes())
            out.append((msg.t, msg))

        return cb

    def last_state(self) -> Any:
        return self.states[-1][1] if self.states else None

    def states_after(self, t: float) -> list[tuple[float, Any]]:
        return [(ts, m) for ts, m in list(self.states) if ts > t]

    def commands_between(self, t0: float, t1: float = math.inf) -> list[tuple[float, Any]]:
        return [(ts, m) for ts, m in list(self.commands) if t0 < ts <= t1]

    def moving(self, speed: float = 0.3) -> bool:
        """Whether the latest command moves the hand faster than ``speed`` (m/s)."""
        if not self.commands or self.last_state() is None:
            return False
        v = self.commands[-1][1].vel
        return self.last_state().mode in MOVING_MODES and math.hypot(*v) > speed

    def tracking_since(self, t: float) -> tuple[float, Any] | None:
        """The first state after ``t`` that follows setpoints again, None if none yet."""
        return next(((ts, m) for ts, m in self.states_after(t) if m.mode in MOVING_MODES), None)


def _at_rest(cmd: Any) -> bool:
    return max(abs(x) for x in (*cmd.vel, *cmd.acc)) < 1e-9


def _cut_and_measure_stop(relay: Relay, bw: BridgeWatch, limits: Any, timeout_s: float) -> dict[str, float]:
    """Cut the link while the hand moves; the watchdog's onset and the hand at rest,
    measured on the bridge's own stamps, against their deadlines."""
    assert wait_for(bw.moving, 30, step=0.005), "the hand never moved fast enough to test a stop"
    wd_before = bw.last_state().counters["watchdog_stops"]
    t_cut = time.time()
    relay.cut()
    time.sleep(0.8)
    # Onset: the first state counting one more watchdog stop.  The state is published
    # every STATE_PERIOD_S, so the onset is at most that much before its stamp.
    onset = next((ts for ts, m in bw.states_after(t_cut) if m.counters["watchdog_stops"] > wd_before), None)
    assert onset is not None, [m.mode for _, m in bw.states_after(t_cut)]
    # The stop begins at most setpoint_timeout_s after the cut (the last setpoint came
    # before it); the worst state the hand reaches before then bounds its stopping time.
    window = bw.commands_between(t_cut - 0.01, t_cut + timeout_s + STATE_PERIOD_S)
    t_s = max(stopping_bound(m.vel, m.acc, limits.brake_acceleration, limits.brake_jerk)[0] for _, m in window)
    after = bw.commands_between(t_cut)
    rest = next((i for i, (_, m) in enumerate(after) if _at_rest(m)), None)
    assert rest is not None, "the hand never came to rest after the cut"
    assert all(_at_rest(m) for _, m in after[rest:]), "the hand moved again while the link was cut"
    t_rest = after[rest][0]
    # Nothing reached the bridge while the link was cut (nothing went round the relay).
    cut_states = bw.states_after(t_cut + SLACK_S)
    assert len({m.counters["setpoints_accepted"] for _, m in cut_states}) == 1, "setpoints arrived during the cut"
    assert len({m.counters["human_accepted"] for _, m in cut_states}) == 1, "human samples arrived during the cut"
    figures = {"onset_s": onset - t_cut, "rest_s": t_rest - t_cut, "stopping_bound_s": t_s}
    assert onset - t_cut <= timeout_s + STATE_PERIOD_S + SLACK_S, figures
    assert t_rest - t_cut <= timeout_s + t_s + SLACK_S, figures
    return figures


def _held(bw: BridgeWatch, t0: float, t1: float) -> None:
    """Between t0 and t1 the bridge reported only stops and commanded only rest."""
    states = [m for ts, m in bw.states_after(t0) if ts <= t1]
    assert states and all(m.mode in STOP_MODES for m in states), [m.mode for m in states]
    cmds = bw.commands_between(t0, t1)
    assert cmds and all(_at_rest(m) for _, m in cmds), "the hand moved while held"


def _counter(bw: BridgeWatch, name: str) -> int:
    return bw.last_state().counters[name]


def _resume_with_one_stream_held(relay: Relay, bw: BridgeWatch, sender: Any, back: str, held: str) -> float:
    """Restore the cut link with ``sender`` (the process behind the ``held`` counter's
    stream) stopped: the ``back`` stream's samples arrive and the hand stays held; once
    ``sender`` continues, the hand tracks again, on a fresh ``held`` sample.  Returns the
    time from the continue to tracking (s)."""
    before = {name: _counter(bw, name) for name in (back, held)}
    sender.send_signal(signal.SIGSTOP)
    try:
        accepted = relay.accepted
        relay.resume()
        assert wait_for(lambda: relay.accepted > accepted, 5), "the bridge never reconnected through the relay"
        assert wait_for(lambda: _counter(bw, back) > before[back], 5), f"{back} never moved on"
        t0 = time.time()
        time.sleep(0.4)
        _held(bw, t0, time.time())
        assert _counter(bw, held) == before[held]
    finally:
        sender.send_signal(signal.SIGCONT)
    t_cont = time.time()
    assert wait_for(lambda: bw.tracking_since(t_cont), 5), [m.mode for _, m in bw.states_after(t_cont)]
    ts, first = bw.tracking_since(t_cont)
    assert first.counters[held] > before[held], f"resumed without a fresh sample ({held})"
    return ts - t_cont


def test_motion_bridge_link_cut_stops_in_time_and_resumes_only_on_fresh_setpoints_and_human(
    procs, tmp_path, sessions, watch
):
    trials = 10
    limits, timeout_s = MotionConfig().limits, MotionConfig().bridge.setpoint_timeout_s
    start_router(procs)
    relay = Relay(procs.port)
    watch.add(lambda: [], stop=relay.close)
    bridge_port = free_tcp_port()
    bridge_cfg = _peer_config(tmp_path / "bridge.json5", [relay.endpoint], [endpoint(bridge_port)])
    rec = trio(procs, tmp_path, trials=trials, seed=3, bridged=True)
    stats = tmp_path / "bridge-stats.json"
    start_client(
        procs, "bridge", "motion-bridge", "--driver", "avatar", "--stats", str(stats),
        connect=relay.endpoint, config=bridge_cfg,
    )  # fmt: skip
    obs_cfg = _peer_config(tmp_path / "observer.json5", [endpoint(bridge_port)], [])
    bw = BridgeWatch(sessions(config_file=str(obs_cfg)), procs.table)
    assert wait_for(lambda: len(records(rec)) >= 1, 90), procs.log("task")[-3000:]
    figures = {}

    # Cut 1, then only setpoints come back (the tracker is stopped): the hand stays held.
    figures["cut1"] = _cut_and_measure_stop(relay, bw, limits, timeout_s)
    figures["cut1"]["resume_after_human_s"] = _resume_with_one_stream_held(
        relay, bw, procs.procs["tracker"], back="setpoints_accepted", held="human_accepted"
    )
    # Cut 2, then only human samples come back (the agent is stopped): the hand stays held.
    figures["cut2"] = _cut_and_measure_stop(relay, bw, limits, timeout_s)
    figures["cut2"]["resume_after_setpoints_s"] = _resume_with_one_stream_held(
        relay, bw, procs.procs["agent"], back="human_accepted", held="setpoints_accepted"
    )

    assert wait_exit(procs.procs["task"], 180) == 0, procs.log("task")[-3000:]
    _session_recorded_once(rec, trials)
    for name in ("agent", "tracker", "bridge", "router"):
        assert procs.alive(name), f"{name} died: {procs.log(name)[-2000:]}"
    procs.procs["bridge"].send_signal(signal.SIGTERM)
    assert wait_exit(procs.procs["bridge"], 10) == 0
    counters = json.loads(stats.read_text())["counters"]
    assert counters["watchdog_stops"] >= 2, counters
    print(f"\nlink cut (s, bridge's own stamps): {json.dumps(figures)}")
