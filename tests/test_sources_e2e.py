"""Every tracker source end to end: `papac task` + `papac agent` + `papac tracker-bridge`,
each its own process, over real Zenoh on loopback.

Judged from the wire, as a monitor would: the agent's ``agent/<id>/state`` must show
the co-actor fresh within 0.5 s of the first hand sample and keep it fresh while
samples flow, and PAPAc's hand (``agent/<id>/setpoint``) must respond to the person's
hand.  Payloads are checked with the codec and read as plain msgpack maps.

How PAPAc responds to a hand it sees (eq 9): it leaves a disc the co-actor's hand is
nearer to and takes one it is nearer to itself.  So the person's hand is parked on
PAPAc's straight path from its rest to the disc (nearer to the disc than PAPAc): PAPAc
must stay off the disc; then the hand goes to the far corner of the person's side:
PAPAc must pick the disc up.  (An agent that does not see the hand holds its decision
and never picks the disc up while a co-actor is present.)
"""

from __future__ import annotations

import bisect
import csv
import math
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import msgpack
from netutil import free_udp_port, records, wait_for
from pythonosc.udp_client import SimpleUDPClient

from papac_net.model import ModelParams
from papac_net.wire import contract as c
from papac_net.wire.codec import decode
from papac_net.wire.session import open_session

AGENT, HUMAN = "papac", "human"
FRESH_WITHIN_S = 0.5  # the first sample -> the agent reports the co-actor fresh
FRESH_SHARE = 0.99  # of agent states while samples flow
PARKED_S = 1.0  # at least this long with the disc out and the hand parked on PAPAc's path
KEEP_OFF_DISC_M = 0.3
# The agent's --stale is 0.25 s: a state is owed "fresh" only if the test's own sender
# sent within 0.15 s of it (0.1 s for delivery and the state's own period).
SENDER_STALL_S = 0.15


@dataclass
class Wire:
    """What the test's own Zenoh session hears: (arrival monotonic s, payload map) per key."""

    procs: Any
    state: list[tuple[float, dict]] = field(default_factory=list)
    setpoint: list[tuple[float, dict]] = field(default_factory=list)
    task: list[tuple[float, dict]] = field(default_factory=list)
    hand: list[tuple[float, dict]] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def __post_init__(self) -> None:
        t = self.procs.table
        self.session = open_session(connect=[self.procs.endpoint])
        self.subs = [
            self.session.declare_subscriber(key, self._cb(kind, into))
            for kind, key, into in (
                (c.Kind.AGENT_STATE, c.agent_state_key(t, AGENT), self.state),
                (c.Kind.AGENT_SETPOINT, c.agent_setpoint_key(t, AGENT), self.setpoint),
                (c.Kind.TASK_STATE, c.task_state_key(t), self.task),
                (c.Kind.TRACKER_HAND, c.tracker_hand_key(t, HUMAN), self.hand),
            )
        ]

    def _cb(self, kind: c.Kind, into: list):
        def cb(sample: Any) -> None:
            now = time.monotonic()
            raw = bytes(sample.payload.to_bytes())
            decode(kind, raw)  # the node's output honours the contract (raises otherwise)
            with self.lock:
                into.append((now, msgpack.unpackb(raw)))

        return cb

    def last_task(self) -> dict:
        with self.lock:
            return self.task[-1][1] if self.task else {}

    def layout(self) -> dict:
        for r in self.session.get(c.task_layout_key(self.procs.table), timeout=2.0):
            if r.ok is not None:
                return msgpack.unpackb(bytes(r.ok.payload.to_bytes()))["layout"]
        raise AssertionError("the task did not answer the layout query")

    def snapshot(self) -> dict[str, list[tuple[float, dict]]]:
        with self.lock:
            return {k: list(getattr(self, k)) for k in ("state", "setpoint", "task", "hand")}

    def close(self) -> None:
        self.session.close()


def _start_task_and_agent(procs, tmp_path: Path, trials: int = 1, seed: int = 1) -> tuple[Wire, Path]:
    rec = tmp_path / "trials.jsonl"
    procs.start("task", "task", "--trials", str(trials), "--seed", str(seed), "--records", str(rec), listen=True)
    procs.start("agent", "agent", "--seed", str(seed + 2))
    wire = Wire(procs)
    # The agent is up and heard once its state arrives; the task once its state carries
    # where the agent's hand is (hand/<id>/actual reached it).
    assert wait_for(lambda: wire.state and AGENT in wire.last_task().get("hands", {}), 30), (
        procs.log("agent")[-2000:] + procs.log("task")[-2000:]
    )
    return wire, rec


def _first_sample_at(wire: Wire) -> float:
    assert wait_for(lambda: wire.hand, 30), "no tracker sample on the wire"
    return wire.hand[0][0]


def _check_fresh(procs, wire: Wire, first_sample: float, until: float, sent: list[float] | None = None) -> dict:
    """Freshness within 0.5 s of the first sample, on the test's own arrival clock, and the share while samples flow.

    ``sent``: when the test itself sends the samples, the times it sent them.  A state
    that follows a stall of the test's own sender (no sample sent for SENDER_STALL_S) is
    not one "while samples flow", and is left out and counted; a stall anywhere
    downstream of the sender (the bridge, Zenoh, the agent) still counts against the share.
    """
    snap = wire.snapshot()
    states = snap["state"]
    fresh = [t for t, s in states if s["coactor_fresh"]]
    assert fresh, "the agent never reported the co-actor fresh (its traceback, if any, is quoted below)"
    lag = fresh[0] - first_sample
    assert lag <= FRESH_WITHIN_S, f"co-actor fresh {lag:.3f} s after the first sample (bound {FRESH_WITHIN_S} s)"
    window = [(t, s["coactor_fresh"]) for t, s in states if fresh[0] <= t <= until]
    flowing = window if sent is None else [(t, f) for t, f in window if _sent_within(sent, t, SENDER_STALL_S)]
    assert len(flowing) >= 20, f"only {len(flowing)} agent states while samples flowed (of {len(window)})"
    share = sum(f for _, f in flowing) / len(flowing)
    if share < FRESH_SHARE:
        stale = [round(t - fresh[0], 3) for t, f in flowing if not f]
        hands = [t for t, _ in snap["hand"] if fresh[0] - 1.0 <= t <= until]
        gaps = sorted(((round(b - a, 3), round(a - fresh[0], 3)) for a, b in zip(hands, hands[1:])), reverse=True)
        raise AssertionError(
            f"co-actor fresh in {share:.1%} of {len(flowing)} states while samples flowed; stale at {stale} s "
            f"after the first fresh state; the largest gaps (s, at s) between tracker samples the test heard: "
            f"{gaps[:3]}"
        )
    return {"lag_s": lag, "states": len(flowing), "sender_stalled": len(window) - len(flowing), "share": share}


def _sent_within(sent: list[float], t: float, within: float) -> bool:
    """Whether a sample was sent in the ``within`` s before ``t`` (``sent`` ascending)."""
    i = bisect.bisect_right(sent, t)
    return i > 0 and t - sent[i - 1] <= within


def _geometry(wire: Wire) -> dict[str, Any]:
    """Where to park: from the task's layout and state (sides, hands)."""
    layout, st = wire.layout(), wire.last_task()
    me = st["hands"][AGENT][:2]
    disc_guess = (layout["disc_x"], sum(layout["disc_y_range"]) / 2)
    person_side = layout["side_" + st["sides"][HUMAN]]
    px, py = person_side["rest_centre"]
    edge_y = layout["width"] if py > layout["width"] / 2 else 0.0
    # The far corner of the person's side, away from the disc end of the table.
    far = (layout["length"] / 2 - 0.08, edge_y + (0.06 if edge_y == 0.0 else -0.06))
    return {"layout": layout, "me": me, "disc_guess": disc_guess, "far": far}


def _on_path(me, disc, f: float = 0.5) -> tuple[float, float]:
    return (me[0] + f * (disc[0] - me[0]), me[1] + f * (disc[1] - me[1]))


def _off_line(p, a, b) -> float:
    (ax, ay), (bx, by) = a, b
    return abs((p[0] - ax) * (by - ay) - (p[1] - ay) * (bx - ax)) / math.hypot(bx - ax, by - ay)


def _check_response(
    procs,
    wire: Wire,
    parked: tuple[float, float],
    t_free: float,
    t_move: float,
    disc: tuple[float, float],
    rest: tuple[float, float],
) -> dict:
    """Hand parked on PAPAc's path: PAPAc stays off the disc; hand gone far: PAPAc picks it up."""
    assert t_move - t_free >= PARKED_S, f"the disc was out for only {t_move - t_free:.2f} s with the hand parked"
    assert _off_line(parked, rest, disc) < 0.1, "the parked hand is not on PAPAc's straight path"
    snap = wire.snapshot()
    sp = [s["p"] for t, s in snap["setpoint"] if t_free <= t <= t_move]
    goals = {s["goal"] for t, s in snap["state"] if t_free + 0.05 <= t <= t_move}
    closest = min(math.dist(p[:2], disc) for p in sp)
    assert closest >= KEEP_OFF_DISC_M, f"PAPAc went for a disc the person's hand was nearer to ({closest:.2f} m)"
    assert "pickup" not in goals, goals
    picked = wait_for(
        lambda: (wire.last_task().get("disc") or {}).get("holder") == AGENT or procs.procs["task"].poll() is not None,
        15,
    )
    picks = [t for t, s in wire.snapshot()["task"] if t > t_move and (s.get("disc") or {}).get("holder") == AGENT]
    assert picked and picks, (
        "PAPAc never picked the disc up once the person's hand was far away; agent log:\n" + procs.log("agent")[-2000:]
    )
    return {"closest_parked_m": closest, "pick_after_s": picks[0] - t_move}


def _min_jerk(a, b, n: int):
    for i in range(1, n + 1):
        s = i / n
        s = 10 * s**3 - 15 * s**4 + 6 * s**5
        yield (a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1]))


# ---------------------------------------------------------------------------


def test_sim_source_is_seen_fresh_and_drives_the_pick_decision(procs, tmp_path):
    """The simulated person: the agent sees it, and eq 9's alpha_s follows its hand."""
    wire, rec = _start_task_and_agent(procs, tmp_path, trials=2, seed=4)
    try:
        procs.start("tracker", "tracker-bridge", "--source", "sim", "--seed", "9")
        first = _first_sample_at(wire)
        assert wait_for(lambda: procs.procs["task"].poll() is not None, 60), procs.log("task")[-2000:]
        assert procs.procs["task"].returncode == 0 and len(records(rec)) == 2
        last_sample = wire.hand[-1][0]
        print("\nsim:", _check_fresh(procs, wire, first, last_sample))
        # Eq 9 from the wire: alpha_s = (sig_s - d_s/R_s) del_s - (sig_sc - d_sc/R_sc) del_sc
        # + impatience * t_free; d_s from PAPAc's setpoint, d_sc from the person's hand.
        p = ModelParams().agent.decision
        snap = wire.snapshot()
        res, spread = [], []
        free_since = None
        for t, s in snap["state"]:
            st = next((x for tt, x in reversed(snap["task"]) if tt <= t), None)
            if st is None or st["phase"] != "free" or st["disc"]["passed_by"] is not None:
                free_since = None
                continue
            free_since = t if free_since is None else free_since
            if t - free_since < 0.05:
                continue  # let the agent's view and ours agree on the disc
            sp = next(x for tt, x in reversed(snap["setpoint"]) if tt <= t)
            hd = next(x for tt, x in reversed(snap["hand"]) if tt <= t)
            disc = st["disc"]["p"][:2]
            d_s, d_sc = math.dist(sp["p"][:2], disc), math.dist(hd["p"][:2], disc)
            expect = (
                (p.sigma_s - d_s / p.R_s) * p.delta_s
                - (p.sigma_sc - d_sc / p.R_sc) * p.delta_sc
                + p.impatience * (t - free_since)
            )
            res.append(abs(s["alpha_s"] - expect))
            spread.append(s["alpha_s"])
        assert len(res) >= 10, f"only {len(res)} agent states with a free disc"
        res.sort()
        median = res[len(res) // 2]
        print(
            f"sim: alpha_s vs eq 9 from the wire: median |error| {median:.3f} over {len(res)} states, "
            f"alpha_s {min(spread):.2f}..{max(spread):.2f}"
        )
        assert median < 0.3, f"alpha_s does not follow the person's hand (median error {median:.2f})"
        assert max(spread) - min(spread) > 1.0, "alpha_s never moved"
    finally:
        wire.close()


def test_replay_source_without_velocity_is_seen_and_steers_papac(procs, tmp_path):
    """A recorded file with positions only (no velocity columns)."""
    wire, rec = _start_task_and_agent(procs, tmp_path)
    try:
        g = _geometry(wire)
        parked = _on_path(g["me"], g["disc_guess"])
        rate, park_s, move_s, far_s = 120, 4.0, 0.5, 3.5
        rows: list[tuple[float, float, float]] = []
        t = 0.0
        for i in range(int(park_s * rate)):  # a still hand sways a few mm
            t = i / rate
            rows.append(
                (
                    t,
                    parked[0] + 0.003 * math.sin(2 * math.pi * 0.7 * t),
                    parked[1] + 0.002 * math.sin(2 * math.pi * 1.1 * t),
                )
            )
        for x, y in _min_jerk(rows[-1][1:], g["far"], int(move_s * rate)):
            t += 1 / rate
            rows.append((t, x, y))
        for _ in range(int(far_s * rate)):
            t += 1 / rate
            rows.append((t, g["far"][0], g["far"][1]))
        path = tmp_path / "person.csv"
        with path.open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["t_s", "actor", "x_m", "y_m", "z_m"])
            w.writerows([f"{t:.4f}", HUMAN, f"{x:.5f}", f"{y:.5f}", "0.0"] for t, x, y in rows)

        procs.start("tracker", "tracker-bridge", "--source", "replay", "--file", str(path))
        first = _first_sample_at(wire)
        assert wait_for(lambda: wire.last_task().get("phase") == "free", 10), procs.log("task")[-2000:]
        t_free = next(t for t, s in wire.snapshot()["task"] if s["phase"] == "free")
        disc = tuple(wire.last_task()["disc"]["p"][:2])
        # The replay leaves the parked spot at park_s into the file: the first sample off it.
        assert wait_for(lambda: any(math.dist(h["p"][:2], parked) > 0.02 for _, h in wire.snapshot()["hand"]), 15)
        t_move = next(t for t, h in wire.snapshot()["hand"] if math.dist(h["p"][:2], parked) > 0.02)
        _check_fresh(procs, wire, first, t_move)  # the symptom first, then what follows from it
        print("\nreplay:", _check_response(procs, wire, parked, t_free, t_move, disc, g["me"]))
        assert wait_for(lambda: procs.procs["tracker"].poll() is not None, 15)  # the file played to its end
        print("replay:", _check_fresh(procs, wire, first, wire.hand[-1][0]))
    finally:
        wire.close()


def _osc_session(procs, tmp_path, with_velocity: bool) -> None:
    port = free_udp_port()
    wire, rec = _start_task_and_agent(procs, tmp_path)
    stop = threading.Event()
    try:
        procs.start("tracker", "tracker-bridge", "--source", "osc", "--osc-port", str(port))
        # The bridge is up (and the agent knows it) once the agent reports the co-actor present.
        assert wait_for(lambda: wire.state[-1][1]["coactor_present"], 30), procs.log("tracker")[-2000:]
        g = _geometry(wire)
        osc = SimpleUDPClient("127.0.0.1", port)
        where = {"p": _on_path(g["me"], g["disc_guess"]), "v": (0.0, 0.0)}
        sent: list[float] = []  # when each sample was sent (monotonic s)

        def person() -> None:  # 100 Hz, as a VR engine would stream it
            while not stop.is_set():
                (x, y), (vx, vy) = where["p"], where["v"]
                args = [x, y, 0.0, vx, vy, 0.0] if with_velocity else [x, y, 0.0]
                osc.send_message(f"/papac/{HUMAN}/hand", args)
                sent.append(time.monotonic())
                time.sleep(0.01)

        threading.Thread(target=person, daemon=True).start()
        assert wait_for(lambda: wire.last_task().get("phase") == "free", 20), procs.log("task")[-2000:]
        t_free = next(t for t, s in wire.snapshot()["task"] if s["phase"] == "free")
        st = wire.last_task()
        disc, rest = tuple(st["disc"]["p"][:2]), st["hands"][AGENT][:2]
        where["p"] = parked = _on_path(rest, disc)  # now exactly on the straight path
        assert wait_for(lambda: time.monotonic() - t_free >= PARKED_S + 0.2, 5)
        t_move = time.monotonic()
        _check_fresh(procs, wire, sent[0], t_move, sent)
        prev = parked
        for x, y in _min_jerk(parked, g["far"], 30):  # 0.3 s to the far corner
            where["p"], where["v"] = (x, y), ((x - prev[0]) / 0.01, (y - prev[1]) / 0.01)
            prev = (x, y)
            time.sleep(0.01)
        where["v"] = (0.0, 0.0)
        out = _check_response(procs, wire, parked, t_free, t_move, disc, rest)
        label = "osc-6" if with_velocity else "osc-3"
        print(f"\n{label}:", out)
        time.sleep(0.3)
        stop.set()
        t_end = time.monotonic()
        print(f"{label}:", _check_fresh(procs, wire, sent[0], t_end, sent))
    finally:
        stop.set()
        wire.close()


def test_osc_source_with_three_values_is_seen_and_steers_papac(procs, tmp_path):
    """OSC x y z, as most VR engines send it: the agent estimates the velocity."""
    _osc_session(procs, tmp_path, with_velocity=False)


def test_osc_source_with_six_values_is_seen_and_steers_papac(procs, tmp_path):
    """OSC x y z vx vy vz."""
    _osc_session(procs, tmp_path, with_velocity=True)
