"""``papac record``: the contract's JSON schemas, loss accounting, the Foxglove scene, a
real session recorded and read back, and a recorder killed with SIGKILL."""

from __future__ import annotations

import collections
import json
import math
import re
import signal
import subprocess
import sys
import time

import msgpack
import pytest
from netutil import GOOD, endpoint, free_tcp_port, malformed, records, wait_for

from papac_net.record import reader, schemas
from papac_net.record.recorder import LIVELINESS_TOPIC, SCENE_TOPIC, Recorder, SeqTracker
from papac_net.record.scene import scene_update
from papac_net.task import load_task_config
from papac_net.wire import contract as c
from papac_net.wire.codec import decode, encode

# ---------------------------------------------------------------------------
# A small JSON-schema checker for the keywords schemas.py emits (the test's own, so the
# generated schemas are judged by something that is not the generator).


def violations(value, s, path="$"):
    out = []
    if "anyOf" in s:
        if all(violations(value, alt, path) for alt in s["anyOf"]):
            out.append(f"{path}: matches no alternative")
        return out
    t = s.get("type")
    kinds = {
        "number": lambda v: isinstance(v, (int, float)) and not isinstance(v, bool),
        "integer": lambda v: isinstance(v, int) and not isinstance(v, bool),
        "boolean": lambda v: isinstance(v, bool),
        "string": lambda v: isinstance(v, str),
        "array": lambda v: isinstance(v, list),
        "object": lambda v: isinstance(v, dict),
        "null": lambda v: v is None,
    }
    if t is not None and not kinds[t](value):
        return [f"{path}: not a {t}"]
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        if not math.isfinite(value):
            out.append(f"{path}: not finite")
        if "minimum" in s and value < s["minimum"]:
            out.append(f"{path}: < minimum")
        if "maximum" in s and value > s["maximum"]:
            out.append(f"{path}: > maximum")
    if "enum" in s and value not in s["enum"]:
        out.append(f"{path}: not in enum")
    if isinstance(value, str):
        if "maxLength" in s and len(value) > s["maxLength"]:
            out.append(f"{path}: too long")
        if "pattern" in s and re.search(s["pattern"], value) is None:
            out.append(f"{path}: pattern")
    if isinstance(value, list):
        if len(value) < s.get("minItems", 0) or len(value) > s.get("maxItems", 1 << 30):
            out.append(f"{path}: length")
        for i, v in enumerate(value):
            out += violations(v, s.get("items", {}), f"{path}[{i}]")
    if isinstance(value, dict):
        props = s.get("properties", {})
        out += [f"{path}.{k}: missing" for k in s.get("required", []) if k not in value]
        if len(value) > s.get("maxProperties", 1 << 30):
            out.append(f"{path}: too many entries")
        extra = s.get("additionalProperties", True)
        for k, v in value.items():
            if "propertyNames" in s:
                out += violations(k, s["propertyNames"], f"{path} key {k!r}")
            if k in props:
                out += violations(v, props[k], f"{path}.{k}")
            elif isinstance(extra, dict):
                out += violations(v, extra, f"{path}.{k}")
    return out


@pytest.mark.parametrize("kind", sorted(GOOD))
def test_payload_schema_accepts_what_the_codec_accepts_and_refuses_what_it_refuses(kind):
    s = schemas.payload_schema(kind)
    assert s["title"] == f"papac.{kind}"
    good = msgpack.unpackb(encode(kind, seq=3, **GOOD[kind][0]))
    assert violations(good, s) == []
    refused = 0
    for name, payload in malformed(kind).items():
        try:
            value = msgpack.unpackb(payload)
        except Exception:  # not msgpack at all: no JSON value to judge
            continue
        if name in ("oversize", "deep", "nan", "inf"):  # size and depth are the codec's; JSON has no NaN
            continue
        assert violations(value, s), f"{kind}/{name} passes the schema but the codec refuses it"
        refused += 1
    assert refused >= 8


def test_payload_schema_follows_the_contract_for_every_kind():
    for kind, spec in c.REGISTRY.items():
        if not spec.has_payload:
            with pytest.raises(ValueError):
                schemas.payload_schema(kind)
            continue
        s = schemas.payload_schema(kind)
        fields = c.HEADER + spec.fields
        assert list(s["properties"]) == [f.name for f in fields]
        assert s["required"] == [f.name for f in fields if f.required or f.nullable]
        json.loads(schemas.encoded(s))  # plain JSON
    state = schemas.payload_schema(c.Kind.TASK_STATE)["properties"]
    assert state["phase"]["enum"] == ["idle", "free", "held", "done"]
    assert {"type": "null"} in state["disc"]["anyOf"]
    assert state["disc"]["anyOf"][0]["properties"]["p"]["maxItems"] == 3


def test_seq_tracker_counts_gaps_not_restarts():
    t = SeqTracker()
    for seq in (0, 1, 2, 5, 6, 0, 1, 2, 10):  # lost 3-4; a restart at 0; lost 3-9
        t.see("k", seq)
    t.see("k", None)
    t.see("j", 7)  # a publisher first heard mid-stream: not a gap
    s = t.summary()
    assert s["keys"]["k"] == {"messages": 10, "invalid": 1, "gaps": 2, "lost": 9, "restarts": 1}
    assert s["keys"]["j"]["gaps"] == 0 and s["gaps"] == 2 and s["messages"] == 11


def test_scene_update_shows_table_targets_disc_and_hands():
    layout = load_task_config(None).layout
    upd = scene_update(
        layout, 1_500_000_000, target=2, disc=(0.1, 0.4, 0.0), agent_hands={"papac": (0.3, 0.1, 0.0)},
        coactor_hands={"human": (0.3, 0.7, 0.0)},
    )  # fmt: skip
    ents = {e["id"]: e for e in upd["entities"]}
    assert set(ents) == {"table", "targets", "disc", "hand/papac", "hand/human"}
    assert ents["table"]["cubes"][0]["size"]["x"] == layout.length
    cyl = ents["targets"]["cylinders"]
    assert len(cyl) == 5 and [t["color"]["a"] for t in cyl].count(1.0) == 1 and cyl[2]["color"]["a"] == 1.0
    assert ents["hand/human"]["spheres"][0]["pose"]["position"]["y"] == 0.7
    assert ents["table"]["timestamp"] == {"sec": 1, "nsec": 500_000_000}
    empty = scene_update(layout, 0)
    assert {e["id"] for e in empty["entities"]} == {"table", "targets"}


# ---------------------------------------------------------------------------
# Real processes.


def _summary_line(text: str) -> dict:
    lines = [ln for ln in text.splitlines() if ln.startswith("{") and '"gaps"' in ln]
    assert lines, text[-2000:]
    return json.loads(lines[-1])


def test_a_session_with_a_motion_bridge_is_recorded_whole(procs, sessions, tmp_path):
    """Task, agent, simulated tracker and an avatar motion bridge (commands at 1 kHz),
    3 trials: every key has a channel, counts match an independent subscriber's, every
    payload decodes, no gaps; liveliness and the Foxglove scene are in the file."""
    table, rec, out = procs.table, tmp_path / "trials.jsonl", tmp_path / "run.mcap"
    procs.start("task", "task", "--trials", "3", "--seed", "4", "--records", str(rec), listen=True)
    procs.start("rec", "record", "--out", str(out))
    seen: collections.Counter[str] = collections.Counter()
    theirs = SeqTracker()

    def count(smp) -> None:
        key = str(smp.key_expr)
        seen[key] += 1
        theirs.see(key, msgpack.unpackb(smp.payload.to_bytes()).get("seq"))

    s = sessions(connect=[procs.endpoint], listen=["tcp/127.0.0.1:0"])
    sub = s.declare_subscriber(c.table_keys(table), count)
    assert wait_for(lambda: out.exists() and out.stat().st_size > 0, 30), procs.log("rec")
    procs.start("tracker", "tracker-bridge", "--source", "sim", "--seed", "11")
    procs.start("agent", "agent", "--seed", "5", "--bridged")
    procs.start("bridge", "motion-bridge", "--driver", "avatar", "--no-realtime")
    assert wait_for(lambda: procs.procs["task"].poll() is not None, 180), procs.log("task")[-2000:]
    assert procs.procs["task"].returncode == 0 and len(records(rec)) == 3
    for name in ("agent", "tracker", "bridge"):
        procs.procs[name].send_signal(signal.SIGTERM)
    for name in ("agent", "tracker", "bridge"):
        procs.procs[name].wait(20)
    time.sleep(1.0)  # the last samples reach both subscribers
    sub.undeclare()
    procs.procs["rec"].send_signal(signal.SIGTERM)
    assert procs.procs["rec"].wait(30) == 0, procs.log("rec")[-2000:]
    summ = _summary_line(procs.log("rec"))

    got = reader.read(out)
    assert not got.truncated, got.error
    topics = got.by_topic()
    used = {
        c.task_state_key(table),
        c.task_events_key(table),
        c.tracker_hand_key(table, "human"),
        c.agent_setpoint_key(table, "papac"),
        c.agent_state_key(table, "papac"),
        c.hand_actual_key(table, "papac"),
        c.bridge_state_key(table, "papac"),
        c.bridge_command_key(table, "papac"),
        *(c.node_status_key(table, r, i) for r, i in (("task", "table"), ("agent", "papac"), ("bridge", "papac"))),
        c.node_status_key(table, "tracker", "human"),
    }
    assert used <= set(topics), sorted(used - set(topics))
    assert set(seen) <= set(topics), sorted(set(seen) - set(topics))
    for key, n in seen.items():
        # Both subscribers heard the same stream; they may differ by what was in flight
        # while each link came up (a publisher links to each subscriber on its own).
        mine = len(topics[key])
        assert abs(mine - n) <= max(30, 0.03 * n), (key, mine, n)
    assert len(topics[c.bridge_command_key(table, "papac")]) > 2000  # the 1 kHz stream is in it
    channels = {ch.topic: ch for ch, _ in got.messages}
    for key in seen:
        kind, _ = c.parse_key(key)
        assert channels[key].message_encoding == "msgpack"
        for m in topics[key]:
            msg = decode(kind, m.data)  # every recorded payload passes the strict codec
            assert m.publish_time == round(msg.t * 1e9) and m.log_time >= m.publish_time - 1_000_000_000
    # No gaps of the recorder's own: a message lost on the way to it was lost to the
    # independent subscriber too (a publisher starved on a loaded machine drops before
    # its links fan out; both then count the same gap).
    assert summ["invalid"] == 0
    other = theirs.summary()["keys"]
    for key, st in summ["keys"].items():
        if key in other:
            assert st["lost"] <= other[key]["lost"] + 2, (key, st, other[key])
    if summ["gaps"]:
        print(
            "\nlost at the publisher (both subscribers):", {k: v["lost"] for k, v in summ["keys"].items() if v["gaps"]}
        )
    assert summ["keys"][c.bridge_command_key(table, "papac")]["messages"] == len(
        topics[c.bridge_command_key(table, "papac")]
    )
    assert reader.summary(out)["gaps"] == summ["gaps"] and reader.summary(out)["keys"] == summ["keys"]
    live = [json.loads(m.data) for m in topics[LIVELINESS_TOPIC]]
    for role, id in (("task", "table"), ("agent", "papac"), ("tracker", "human"), ("bridge", "papac")):
        key = c.alive_key(table, role, id)
        assert {"key": key, "alive": True} in live, (key, live)
    assert {"key": c.alive_key(table, "agent", "papac"), "alive": False} in live
    scenes = [json.loads(m.data) for m in topics[SCENE_TOPIC]]
    assert len(scenes) > 30
    assert any({"disc", "hand/papac", "hand/human"} <= {e["id"] for e in u["entities"]} for u in scenes)
    assert any(ch.topic == "/papac/bridge_log" for ch, _ in got.messages)


PUBLISHER = """
import sys, time
from papac_net.wire.session import open_session
from papac_net.wire.codec import encode
s = open_session(listen=[{ep!r}], connect=[])
pub = s.declare_publisher({key!r})
print("ready", flush=True)
seq, t0 = 0, time.monotonic()
while True:
    pub.put(encode("tracker_hand", seq=seq, p=[0.1, 0.2, 0.0]))
    seq += 1
    time.sleep(max(0.0, t0 + seq / {rate} - time.monotonic()))
"""


SETTLE_S = 0.25


def test_a_recorder_killed_with_sigkill_leaves_a_readable_file(procs, children, tmp_path):
    key, rate = c.tracker_hand_key(procs.table, "human"), 500
    pub = children(PUBLISHER.format(ep=endpoint(procs.port), key=key, rate=rate))
    pub.expect("ready", 30)
    out = tmp_path / "killed.mcap"
    procs.start("rec", "record", "--out", str(out))
    assert wait_for(lambda: out.exists() and out.stat().st_size > 20_000, 30), procs.log("rec")
    time.sleep(2.0)
    killed_ns = time.time_ns()
    procs.procs["rec"].kill()
    procs.procs["rec"].wait(10)
    got = reader.read(out)
    msgs = got.by_topic()[key]
    assert reader.summary(out) is None  # it never closed
    # Zenoh can miss one message while a new subscriber's link comes up (within the
    # first few of the stream, about 1 subscription in 40 on a loaded machine, with
    # either congestion control: docs/recording.md), so the stream is judged from
    # SETTLE_S after its first message; what is left still spans several flushes.
    settled = [m for m in msgs if m.log_time >= msgs[0].log_time + SETTLE_S * 1e9]
    seqs = [decode("tracker_hand", m.data).seq for m in settled]
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs))), "a message lost inside the readable part"
    # Flushed every 0.5 s: at most about that much is lost at the end.
    assert msgs[-1].log_time >= killed_ns - 1_500_000_000, (killed_ns - msgs[-1].log_time) / 1e9
    span = (msgs[-1].log_time - msgs[0].log_time) / 1e9
    assert len(msgs) >= 0.8 * span * rate and span > 1.0


@pytest.mark.parametrize(
    "argv, says",
    [
        (["record", "--out", "{tmp}/r.mcap", "--flush", "5"], "argument --flush: must be a number > 0 and <= 1"),
        (["record", "--out", "{tmp}/r.mcap", "--table", "bad/table"], "table must match"),
        (["replay", "{tmp}/nowhere.mcap"], "argument file: no readable file"),
        (["replay", "--speed", "0", "{tmp}/nowhere.mcap"], "argument --speed: must be a number > 0"),
        (["report", "{tmp}/nowhere", "--out", "{tmp}/rep"], "no such records file"),
    ],
)
def test_bad_arguments_get_one_line_errors(tmp_path, argv, says):
    res = subprocess.run(
        [sys.executable, "-m", "papac_net.cli", *(a.format(tmp=tmp_path) for a in argv)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert res.returncode != 0 and says in res.stderr, res.stderr
    assert "Traceback" not in res.stderr
    assert not (tmp_path / "r.mcap").exists()


def test_the_recorder_keeps_payloads_it_cannot_decode_and_keys_outside_the_contract(tmp_path):
    path = tmp_path / "odd.mcap"
    rec = Recorder(path, load_task_config(None).layout, "t1")
    hand = c.tracker_hand_key("t1", "human")
    good = encode("tracker_hand", seq=0, t=1700000000.5, p=[0.1, 0.2, 0.0])
    bad = malformed("tracker_hand")["nan"]
    rec.sample(hand, good, 1_700_000_001_000_000_000)
    rec.sample(hand, bad, 1_700_000_002_000_000_000)
    rec.sample("papac/t1/something/new", b"\x01\x02", 1_700_000_003_000_000_000)
    summ = rec.close()
    assert summ["invalid"] == 2 and summ["messages"] == 3 and summ["keys"][hand]["invalid"] == 1
    got = reader.read(path)
    msgs = {(ch.topic, m.data): (ch, m) for ch, m in got.messages}
    ch, m = msgs[(hand, good)]
    assert m.publish_time == 1_700_000_000_500_000_000 and m.log_time == 1_700_000_001_000_000_000
    ch, m = msgs[(hand, bad)]  # kept byte for byte; its publish time is its receive time
    assert m.publish_time == m.log_time == 1_700_000_002_000_000_000
    ch, m = msgs[("papac/t1/something/new", b"\x01\x02")]
    assert ch.schema_id == 0 and ch.message_encoding == "msgpack"
    # Decoded, only the good sample is left: the bad payload and the foreign key are skipped.
    seen = list(got.decoded((c.Kind.TRACKER_HAND,)))
    assert [(t, kind, params) for t, kind, params, _ in seen] == [
        (1_700_000_001_000_000_000, c.Kind.TRACKER_HAND, {"table": "t1", "actor": "human"})
    ]
    assert list(seen[0][3].p) == [0.1, 0.2, 0.0]
    assert list(got.decoded((c.Kind.TASK_STATE,))) == []


def test_a_demo_with_record_makes_a_whole_file_that_replay_plays(tmp_path, sessions, watch):
    """``papac demo --record`` with the motion bridge in the loop (1 kHz commands): the file
    reads back whole, with a channel for every key the session used and the recorder's
    loss accounting; ``papac replay`` puts it back on another table."""
    run, mcap_path = tmp_path / "run", tmp_path / "run" / "run.mcap"
    out = subprocess.run(
        [sys.executable, "-m", "papac_net.cli", "demo", "--trials", "3", "--driver", "avatar", "--record",
         str(mcap_path), "--out", str(run), "--json", "--timeout", "240"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    watch.add_text("demo", out.stdout + out.stderr)
    watch.add_dir(run)
    assert out.returncode == 0, out.stderr[-3000:]
    rec = reader.read(mcap_path)
    assert not rec.truncated, rec.error
    topics = rec.by_topic()
    for kind_key in (
        "task/state",
        "task/events",
        "tracker/human/hand",
        "agent/papac/setpoint",
        "agent/papac/state",
        "hand/papac/actual",
        "bridge/papac/state",
        "bridge/papac/command",
        "status/task/table",
    ):
        assert f"papac/demo/{kind_key}" in topics, sorted(topics)
    assert len(topics["papac/demo/bridge/papac/command"]) > 1000  # the 1 kHz stream
    summary = reader.summary(mcap_path)
    assert summary is not None and summary["messages"] > 5000
    print(f"\ndemo --record: {summary['messages']} messages, gaps {summary['gaps']}, lost {summary['lost']}")
    # Publishers on a starved machine may drop (Zenoh's congestion control); the recorder
    # counts each such gap. On a quiet machine this is 0 (docs/recording.md).
    assert summary["lost"] <= 0.005 * summary["messages"], summary
    # Replayed on another table at 4x: a subscriber there gets the task's states, decodable.
    port = free_tcp_port()
    s = sessions(listen=[endpoint(port)], connect=[])
    got: list[bytes] = []
    s.declare_subscriber("papac/other/task/state", lambda smp: got.append(smp.payload.to_bytes()))
    replay = subprocess.run(
        [sys.executable, "-m", "papac_net.cli", "replay", str(mcap_path), "--table", "other", "--speed", "4",
         "--connect", endpoint(port), "--listen", "tcp/127.0.0.1:0"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    watch.add_text("replay", replay.stdout + replay.stderr)
    assert replay.returncode == 0, replay.stderr[-2000:]
    want = len(topics["papac/demo/task/state"])
    assert wait_for(lambda: len(got) >= 0.95 * want, 10), (len(got), want)
    assert all(decode("task_state", b).v == 1 for b in got)
