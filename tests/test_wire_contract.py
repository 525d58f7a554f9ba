"""The wire contract and its codec, without any network."""

from __future__ import annotations

import copy
import logging
import math
import re
import time
from pathlib import Path
from typing import Any

import msgpack
import msgspec
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from papac_net.wire import contract as c
from papac_net.wire.codec import MESSAGE_TYPES, REASONS, UNSET, Inbox, Outbox, WireError, decode, encode
from papac_net.wire.contract import REGISTRY, Kind

DOCS = Path(__file__).resolve().parents[1] / "docs" / "keys.md"
PAYLOAD_KINDS = [k for k, s in REGISTRY.items() if s.has_payload]

# One valid body (without the header) per payload kind.
VALID: dict[Kind, dict[str, Any]] = {
    Kind.TRACKER_HAND: {"p": [0.1, 0.2, 0.05], "vel": [0.0, -0.5, 0.1]},
    Kind.TASK_STATE: {
        "trial": 3,
        "block": 0,
        "phase": "held",
        "disc": {"p": [-0.6, 0.4, 0.0], "holder": "human", "passed_by": None},
        "target": {"index": 2, "p": [0.6, 0.418]},
        "sides": {"human": "A", "papac": "B"},
        "trials_completed": 3,
        "trials_total": 300,
    },
    Kind.TASK_LAYOUT: {
        "table": {"length": 1.65, "width": 0.836},
        "targets": [[0.6, 0.0836], [0.6, 0.2508]],
        "colours": ["red", "yellow"],
        "n": 5,
        "flag": True,
        "none": None,
    },
    Kind.TASK_EVENTS: {"kind": "pick", "trial": 3, "actor": "human", "p": [-0.6, 0.4, 0.0]},
    Kind.TASK_CONTROL: {"command": "pause", "by": "experimenter"},
    Kind.AGENT_SETPOINT: {"p": [0.3, 0.7, 0.1], "vel": [0.1, 0.0, 0.0], "src_seq": 41},
    Kind.AGENT_STATE: {
        "goal": "pickup",
        "x_s": 0.4,
        "x_p": -0.2,
        "alpha_s": 1.5,
        "alpha_p": 0.0,
        "coactor_present": True,
        "coactor_fresh": False,
        "rejected": {"papac/default/tracker/human/hand": 2},
    },
    Kind.HAND_ACTUAL: {"p": [0.3, 0.7, 0.1]},
    Kind.BRIDGE_STATE: {
        "mode": "slowed",
        "separation_m": 0.42,
        "s_p_m": 0.3,
        "v_scale": 0.5,
        "counters": {"protective_stops": 1},
        "held": False,
        "keep_out": {"centre": [-0.14, 0.26], "radius": 0.22, "tail": [0.0, -1.0]},
    },
    Kind.BRIDGE_COMMAND: {"p": [0.3, 0.7, 0.1], "vel": [0.1, 0.0, 0.0], "acc": [1.0, 0.0, -2.0]},
    Kind.NODE_STATUS: {
        "accepted": {"papac/t/task/state": 120},
        "rejected": {"papac/t/task/state": 2},
        "errors": {},
        "uptime_s": 12.5,
    },
}


def raw(kind: Kind, **changes: Any) -> dict[str, Any]:
    """A valid wire map for ``kind`` with ``changes`` applied (``...`` deletes)."""
    d = {"v": 1, "t": 1.7e9, "seq": 7, **copy.deepcopy(VALID[kind])}
    for k, v in changes.items():
        if v is ...:
            d.pop(k, None)
        else:
            d[k] = v
    return d


def reason_of(kind: Kind, payload: bytes) -> str:
    with pytest.raises(WireError) as ei:
        decode(kind, payload)
    assert ei.value.kind == kind
    return ei.value.reason


def pack(obj: Any) -> bytes:
    return msgpack.packb(obj, use_bin_type=True)


def test_every_kind_has_a_valid_example():
    assert set(VALID) == set(PAYLOAD_KINDS)


# ---------------------------------------------------------------------------
# Round trips.


def as_wire(x: Any) -> Any:
    """A decoded message (or part of one) back in wire form: maps and lists, UNSET gone."""
    return msgpack.unpackb(msgspec.msgpack.encode(x))


@pytest.mark.parametrize("kind", PAYLOAD_KINDS)
def test_round_trip(kind):
    data = encode(kind, seq=7, t=1.7e9, **VALID[kind])
    assert len(data) <= REGISTRY[kind].max_bytes
    out = decode(kind, data)
    assert type(out) is MESSAGE_TYPES[kind]
    assert out.v == 1 and out.t == 1.7e9 and out.seq == 7
    if REGISTRY[kind].open_fields:
        assert out.content == VALID[kind]
        return
    for name, value in VALID[kind].items():
        assert as_wire(getattr(out, name)) == value, name
    # Every schema field is an attribute of the message, absent optionals UNSET.
    assert out.__struct_fields__ == tuple(f.name for f in c.HEADER + REGISTRY[kind].fields)
    for f in REGISTRY[kind].fields:
        if f.name not in VALID[kind]:
            assert getattr(out, f.name) is UNSET, f.name


@pytest.mark.parametrize("kind", PAYLOAD_KINDS)
def test_decode_of_the_raw_map(kind):
    assert decode(kind, pack(raw(kind))).seq == 7


def test_messages_are_immutable_and_typed():
    msg = decode("task_state", pack(raw(Kind.TASK_STATE)))
    assert msg.disc.holder == "human" and msg.disc.passed_by is None and msg.target.index == 2
    assert msg.disc.p == (-0.6, 0.4, 0.0) and msg.hands is UNSET and not msg.hands
    with pytest.raises(AttributeError):
        msg.phase = "done"  # type: ignore[misc]


def test_encode_fills_v_and_t_and_takes_numpy():
    before = time.time()
    out = decode(
        "tracker_hand", encode("tracker_hand", seq=np.int64(3), p=np.array([1, 2, 3]), vel=(np.float32(0.5), 0, 0))
    )
    assert out.v == 1 and before <= out.t <= time.time() + 1
    assert out.seq == 3 and out.p == (1.0, 2.0, 3.0) and out.vel == (0.5, 0.0, 0.0)
    assert all(type(x) is float for x in out.p)


def test_optional_absent_is_unset_nil_is_refused_and_encode_omits_none():
    assert decode("tracker_hand", pack(raw(Kind.TRACKER_HAND, vel=...))).vel is UNSET
    assert reason_of(Kind.TRACKER_HAND, pack(raw(Kind.TRACKER_HAND, vel=None))) == "type"
    data = encode("tracker_hand", seq=0, p=[0, 0, 0], vel=None)
    assert "vel" not in msgpack.unpackb(data)


def test_nullable_must_be_present():
    state = raw(Kind.TASK_STATE)
    del state["disc"]["passed_by"]
    assert reason_of(Kind.TASK_STATE, pack(state)) == "missing"
    assert decode("task_state", pack(raw(Kind.TASK_STATE, disc=None, target=None))).disc is None


def test_int_accepted_as_float_but_bool_is_not_a_number():
    assert decode("agent_state", pack(raw(Kind.AGENT_STATE, x_s=2))).x_s == 2.0
    assert reason_of(Kind.AGENT_STATE, pack(raw(Kind.AGENT_STATE, x_s=True))) == "type"
    assert reason_of(Kind.TRACKER_HAND, pack(raw(Kind.TRACKER_HAND, seq=True))) == "type"
    assert reason_of(Kind.TRACKER_HAND, pack(raw(Kind.TRACKER_HAND, p=[True, 0.0, 0.0]))) == "type"
    assert reason_of(Kind.TRACKER_HAND, pack(raw(Kind.TRACKER_HAND, seq=1.0))) == "type"
    with pytest.raises(WireError, match="type"):
        encode("agent_setpoint", seq=0, p=[0, 0, 0], vel=[0, 0, 0], src_seq=np.True_)


def test_unknown_fields_ignored_on_decode_refused_on_encode():
    out = decode("tracker_hand", pack(raw(Kind.TRACKER_HAND, future_field=[1, 2], **{"3": 4})))
    assert not hasattr(out, "future_field") and out.seq == 7
    # A map key that is not a string is no field name a sender could add: a type error.
    assert reason_of(Kind.TRACKER_HAND, pack({**raw(Kind.TRACKER_HAND), 5: "x"})) == "type"
    with pytest.raises(WireError) as ei:
        encode("tracker_hand", seq=0, p=[0, 0, 0], velocity=[0, 0, 0])
    assert ei.value.reason == "unknown_field" and "velocity" in str(ei.value)


def test_layout_is_open_ended_but_validated():
    out = decode("task_layout", pack(raw(Kind.TASK_LAYOUT, extra={"deep": [1, {"x": 2.5}]})))
    assert out.content["extra"] == {"deep": [1, {"x": 2.5}]} and out.content["targets"][1] == [0.6, 0.2508]
    assert "v" not in out.content and "seq" not in out.content
    assert reason_of(Kind.TASK_LAYOUT, pack(raw(Kind.TASK_LAYOUT, bad={"x": math.nan}))) == "non_finite"
    assert reason_of(Kind.TASK_LAYOUT, pack(raw(Kind.TASK_LAYOUT, bad=b"bytes"))) == "type"
    assert reason_of(Kind.TASK_LAYOUT, pack({**raw(Kind.TASK_LAYOUT), 1: 2})) == "type"
    assert decode("task_layout", encode("task_layout", seq=0, rest=np.array([[0.3, 0.15]]))).content["rest"] == [
        [0.3, 0.15]
    ]


# ---------------------------------------------------------------------------
# Every rejection reason, for every kind.

# For each kind, a field to break in each way (top-level name, replacement value).
FLOAT_FIELD = {k: "t" for k in PAYLOAD_KINDS}  # every kind has t
SHAPE = {
    Kind.TRACKER_HAND: ("p", [0.0, 0.0]),
    Kind.TASK_STATE: ("sides", {f"a{i}": "A" for i in range(17)}),
    Kind.TASK_LAYOUT: ("deep", [[[[[[[[[[1]]]]]]]]]]),
    Kind.TASK_EVENTS: ("p", [0.0, 0.0, 0.0, 0.0]),
    Kind.TASK_CONTROL: ("note", "x" * 257),
    Kind.AGENT_SETPOINT: ("vel", []),
    Kind.AGENT_STATE: ("rejected", {"k" * 300: 1}),
    Kind.HAND_ACTUAL: ("p", [0.0]),
    Kind.BRIDGE_STATE: ("counters", {f"c{i}": 1 for i in range(65)}),
    Kind.BRIDGE_COMMAND: ("acc", [0.0, 0.0]),
    Kind.NODE_STATUS: ("rejected", {f"k{i}": 1 for i in range(65)}),
}
MAGNITUDE = {
    Kind.TRACKER_HAND: ("p", [0.0, 11.0, 0.0]),
    Kind.TASK_STATE: ("trials_total", -1),
    Kind.TASK_LAYOUT: ("seq", -1),
    Kind.TASK_EVENTS: ("trial", -2),
    Kind.TASK_CONTROL: ("seq", -1),
    Kind.AGENT_SETPOINT: ("vel", [0.0, 0.0, 51.0]),
    Kind.AGENT_STATE: ("alpha_p", 1e7),
    Kind.HAND_ACTUAL: ("p", [-10.5, 0.0, 0.0]),
    Kind.BRIDGE_STATE: ("v_scale", 1.5),
    Kind.BRIDGE_COMMAND: ("acc", [1001.0, 0.0, 0.0]),
    Kind.NODE_STATUS: ("uptime_s", -1.0),
}


@pytest.mark.parametrize("kind", PAYLOAD_KINDS)
def test_every_reason_rejects_every_kind(kind):
    ok = raw(kind)
    cases: dict[str, list[bytes]] = {
        "type": [pack(raw(kind, seq="7")), pack(raw(kind, t=[1.0]))],
        "shape": [pack(raw(kind, **{SHAPE[kind][0]: SHAPE[kind][1]}))],
        "missing": [pack(raw(kind, t=...)), pack(raw(kind, seq=...))],
        "non_finite": [pack(raw(kind, t=math.nan)), pack(raw(kind, t=math.inf)), pack(raw(kind, t=-math.inf))],
        "magnitude": [
            pack(raw(kind, t=-1.0)),
            pack(raw(kind, t=1e12)),
            pack(raw(kind, **{MAGNITUDE[kind][0]: MAGNITUDE[kind][1]})),
        ],
        "oversize": [pack(raw(kind, pad="x" * REGISTRY[kind].max_bytes))],
        "version": [
            pack(raw(kind, v=2)),
            pack(raw(kind, v=0)),
            pack(raw(kind, v=...)),
            pack(raw(kind, v="1")),
            pack(raw(kind, v=True)),
            pack(raw(kind, v=1.0)),
        ],
        "not_msgpack": [b"", b"\xc1", pack(ok)[:-1], pack(ok) + b"\x00", b"\xa3\xff\xfe\xfd", b"\x81\x91\x01\x02"],
        "not_map": [pack([1, 2]), pack(1), pack("v"), pack(None), pack(b"\x01")],
    }
    assert set(cases) | {"value", "unknown_field", "internal"} == set(REASONS)
    for reason, payloads in cases.items():
        for payload in payloads:
            assert reason_of(kind, payload) == reason, (reason, payload[:60])


def test_oversize_is_judged_before_parsing():
    junk = b"\xc1" * (c.SMALL_MAX_BYTES + 1)  # not msgpack either; size wins
    assert reason_of(Kind.TRACKER_HAND, junk) == "oversize"
    assert len(pack(raw(Kind.TASK_STATE, pad="x" * 8000))) > c.SMALL_MAX_BYTES
    assert decode("task_state", pack(raw(Kind.TASK_STATE, pad="x" * 8000)))  # 64 KiB kind


def _bad_values(ft: c.FieldType) -> list[tuple[Any, str]]:
    """Values that break ``ft``, with the reason each must produce."""
    if isinstance(ft, c.Float):
        return [
            ("1.0", "type"),
            (True, "type"),
            (None, "type"),
            (math.nan, "non_finite"),
            (math.inf, "non_finite"),
            (ft.hi * 2 + 1, "magnitude"),
            (ft.lo - 1e9, "magnitude"),
        ]
    if isinstance(ft, c.Int):
        out = [(1.0, "type"), (True, "type"), ("1", "type"), (ft.lo - 1, "magnitude")]
        return out + ([(ft.hi + 1, "magnitude")] if ft.hi < c.UINT64_MAX else [])  # 2^64 is not msgpack
    if isinstance(ft, c.Bool):
        return [(1, "type"), ("true", "type")]
    if isinstance(ft, c.Choice):
        return [(1, "type"), ("bogus", "value"), (ft.options[0].upper() + "!", "value")]
    if isinstance(ft, c.Ident):
        return [(1, "type"), ("a/b", "value"), ("*", "value"), ("", "value"), ("x" * 65, "value")]
    if isinstance(ft, c.Text):
        return [(1, "type"), ("x" * (ft.max_len + 1), "shape")]
    if isinstance(ft, c.Vec):
        return [
            ("abc", "type"),
            ({"x": 1}, "type"),
            ([0.0] * (ft.n - 1), "shape"),
            ([0.0] * (ft.n + 1), "shape"),
            ([0.0] * (ft.n - 1) + ["x"], "type"),
            ([math.nan] + [0.0] * (ft.n - 1), "non_finite"),
            ([0.0] * (ft.n - 1) + [-math.inf], "non_finite"),
            ([ft.limit * 1.01] + [0.0] * (ft.n - 1), "magnitude"),
        ]
    if isinstance(ft, c.Struct):
        return [([], "type"), ("x", "type")]
    if isinstance(ft, c.MapOf):
        return [
            ([], "type"),
            (
                {"k": "not-a-valid-value" if not isinstance(ft.value, c.Choice) else "Z"},
                "type" if not isinstance(ft.value, c.Choice) else "value",
            ),
        ]
    raise AssertionError(ft)


def _field_cases(kind: Kind):
    """(wire map, expected reason, label) for every field of every kind, nested too."""

    def walk(fields, get_parent, label):
        for f in fields:
            for bad, reason in _bad_values(f.type):
                if bad is None and f.nullable:
                    continue
                d = raw(kind)
                get_parent(d)[f.name] = bad
                yield d, reason, f"{label}{f.name}={bad!r:.30}"
            if f.required:
                d = raw(kind)
                del get_parent(d)[f.name]
                yield d, "missing", f"{label}{f.name} absent"
            elif not f.nullable:
                d = raw(kind)
                get_parent(d).pop(f.name, None)
                yield d, None, f"{label}{f.name} absent (optional)"
            if isinstance(f.type, c.Struct):
                yield from walk(f.type.fields, lambda d, g=get_parent, n=f.name: g(d)[n], f"{label}{f.name}.")

    yield from walk(REGISTRY[kind].fields, lambda d: d, "")


@pytest.mark.parametrize("kind", [k for k in PAYLOAD_KINDS if not REGISTRY[k].open_fields])
def test_every_field_is_checked(kind):
    n = 0
    for d, reason, label in _field_cases(kind):
        n += 1
        if reason is None:
            decode(kind, pack(d))
        else:
            assert reason_of(kind, pack(d)) == reason, label
    assert n >= len(REGISTRY[kind].fields)


def test_encode_refuses_what_decode_would():
    with pytest.raises(WireError) as ei:
        encode("tracker_hand", seq=0, p=[0, math.nan, 0])
    assert ei.value.reason == "non_finite"
    with pytest.raises(WireError) as ei:
        encode("task_events", seq=0, kind="teleport", trial=0, actor=None)
    assert ei.value.reason == "value"
    with pytest.raises(WireError) as ei:
        encode("tracker_hand", seq=0)
    assert ei.value.reason == "missing"
    with pytest.raises(WireError) as ei:
        encode("tracker_hand", seq=0, p=[0, 0, 0], v=2)
    assert ei.value.reason == "version"
    with pytest.raises(WireError) as ei:
        encode("agent_state", **VALID[Kind.AGENT_STATE] | {"rejected": {f"k{i:04d}" * 60: 1 for i in range(64)}}, seq=0)
    assert ei.value.reason == "oversize" or ei.value.reason == "shape"
    with pytest.raises(ValueError):
        encode("alive", seq=0)  # liveliness has no payload


# ---------------------------------------------------------------------------
# Fuzz: nothing but WireError ever escapes decode.

msgpack_values = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(2**63), 2**64 - 1)
    | st.floats()
    | st.text(max_size=20)
    | st.binary(max_size=20),
    lambda inner: (
        st.lists(inner, max_size=5)
        | st.dictionaries(st.text(max_size=8) | st.integers(-(2**63), 2**64 - 1), inner, max_size=5)
    ),
    max_leaves=30,
)


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.binary(max_size=200), kind=st.sampled_from(PAYLOAD_KINDS))
def test_fuzz_random_bytes(data, kind):
    try:
        decode(kind, data)
    except WireError as e:
        assert e.reason in REASONS


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(obj=msgpack_values, kind=st.sampled_from(PAYLOAD_KINDS))
def test_fuzz_random_msgpack(obj, kind):
    try:
        decode(kind, pack(obj))
    except WireError as e:
        assert e.reason in REASONS


@settings(max_examples=600, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(kind=st.sampled_from(PAYLOAD_KINDS), data=st.data())
def test_fuzz_mutated_valid_payloads(kind, data):
    d = raw(kind)
    name = data.draw(st.sampled_from(sorted(d)))
    d[name] = data.draw(msgpack_values)
    try:
        out = decode(kind, pack(d))
    except WireError as e:
        assert e.reason in REASONS
    else:
        assert out.v == 1


@settings(max_examples=200, deadline=None)
@given(kind=st.sampled_from(PAYLOAD_KINDS), cut=st.integers(0, 400), flip=st.integers(0, 255))
def test_fuzz_corrupted_valid_payloads(kind, cut, flip):
    data = bytearray(pack(raw(kind)))
    data[cut % len(data)] ^= flip
    try:
        decode(kind, bytes(data))
    except WireError as e:
        assert e.reason in REASONS


# ---------------------------------------------------------------------------
# Inbox / Guard.


class FakeClock:
    def __init__(self) -> None:
        self.now = 1000.0

    def __call__(self) -> float:
        return self.now


def test_inbox_counts_per_key_and_reason_and_never_raises():
    clock = FakeClock()
    inbox = Inbox(clock=clock)
    good = encode("tracker_hand", seq=0, p=[0, 0, 0])
    assert inbox.decode("tracker_hand", "k1", good).seq == 0
    assert inbox.decode("tracker_hand", "k1", b"\xc1") is None
    assert inbox.decode("tracker_hand", "k1", pack(raw(Kind.TRACKER_HAND, v=9))) is None
    assert inbox.decode("tracker_hand", "k2", b"") is None
    assert inbox.decode("tracker_hand", "k2", object()) is None  # not even bytes
    assert inbox.rejections() == {"k1": {"not_msgpack": 1, "version": 1}, "k2": {"not_msgpack": 2}}
    assert inbox.rejected_counts() == {"k1": 2, "k2": 2}
    assert inbox.accepted_counts() == {"k1": 1}
    clock.now += 0.25
    assert inbox.age("k1") == 0.25 and inbox.age("k2") is None
    guard = inbox.guard("tracker_hand", "k3")
    assert guard(good) is not None and guard(b"x") is None and guard.age() == 0.0
    with pytest.raises(ValueError):
        inbox.guard("no_such_kind", "k")


def test_inbox_counts_a_receiver_side_rejection_like_a_codec_one():
    """``Inbox.reject``: a payload the contract lets through but its receiver cannot use
    (the agent node's keep_out with a tail that is not a unit vector) is counted as "value"."""
    inbox = Inbox(clock=FakeClock())
    inbox.decode("tracker_hand", "k", b"\xc1")
    inbox.reject("bridge_state", "k", "keep_out.tail: expected a unit vector, got (0.0, 0.0)")
    assert inbox.rejections() == {"k": {"not_msgpack": 1, "value": 1}}
    assert inbox.rejected_counts() == {"k": 2}


def test_inbox_logs_at_most_once_per_second_per_key(caplog):
    clock = FakeClock()
    inbox = Inbox(clock=clock)
    caplog.set_level(logging.WARNING, logger="papac_net.wire")
    for _ in range(100):  # 100 rejections within one second: one log line
        inbox.decode("tracker_hand", "a", b"\xc1")
        clock.now += 0.005
    assert len(caplog.records) == 1 and "a" in caplog.records[0].getMessage()
    inbox.decode("tracker_hand", "b", b"\xc1")  # another key logs on its own
    assert len(caplog.records) == 2
    clock.now += 0.6  # > 1 s since the first log of "a"
    inbox.decode("tracker_hand", "a", b"\xc1")
    assert len(caplog.records) == 3
    assert "+99 more" in caplog.records[2].getMessage()
    assert inbox.rejected_counts()["a"] == 101


def test_inbox_bounds_the_number_of_keys():
    inbox = Inbox(max_keys=3)
    for i in range(10):
        inbox.decode("tracker_hand", f"k{i}", b"\xc1")
    counts = inbox.rejected_counts()
    assert len(counts) == 4 and counts[Inbox.OTHER_KEYS] == 7


class FakeSample:
    def __init__(self, kind, payload, key="papac/t/tracker/A/hand"):
        self.kind, self.key_expr, self.payload = kind, key, payload


def test_inbox_callback_skips_delete_and_rejects():
    from zenoh import SampleKind

    got = []
    cb = Inbox().callback("tracker_hand", lambda key, msg: got.append((key, msg.seq)))
    cb(FakeSample(SampleKind.PUT, encode("tracker_hand", seq=4, p=[0, 0, 0])))
    cb(FakeSample(SampleKind.PUT, b"junk"))
    cb(FakeSample(SampleKind.DELETE, b""))
    assert got == [("papac/t/tracker/A/hand", 4)]


def test_inbox_callback_counts_a_raising_receiver_as_an_error_not_a_rejection(caplog):
    """A handler that raises on accepted input is a bug: counted per key in ``errors``,
    logged with its traceback at most once a second, never raised into Zenoh's thread."""
    from zenoh import SampleKind

    clock = FakeClock()
    inbox = Inbox(clock=clock)
    caplog.set_level(logging.WARNING, logger="papac_net.wire")

    def broken(key, msg):
        raise TypeError("'UnsetType' object is not subscriptable")

    cb = inbox.callback("tracker_hand", broken)
    good = encode("tracker_hand", seq=0, p=[0, 0, 0])
    for _ in range(50):
        cb(FakeSample(SampleKind.PUT, good))
    cb(FakeSample(SampleKind.PUT, b"junk"))
    assert inbox.error_counts() == {"papac/t/tracker/A/hand": 50}
    assert inbox.rejected_counts() == {"papac/t/tracker/A/hand": 1}
    assert inbox.accepted_counts() == {"papac/t/tracker/A/hand": 50}
    errors = [r for r in caplog.records if "error handling" in r.getMessage()]
    assert len(errors) == 1 and errors[0].exc_info is not None


def test_outbox_owns_seq():
    sent = []
    out = Outbox("hand_actual", sent.append, clock=lambda: 123.0)
    out.send(p=[0, 0, 0])
    out.send(p=[0, 0, 1])
    with pytest.raises(WireError):
        out.send(p=[0, 0, 99])  # refused, and the seq is not spent
    out.send(p=[0, 0, 2])
    assert [decode("hand_actual", b).seq for b in sent] == [0, 1, 2]
    assert decode("hand_actual", sent[0]).t == 123.0 and out.next_seq == 3


# ---------------------------------------------------------------------------
# Keys, identifiers, docs.


@pytest.mark.parametrize("name", ["a", "A-1_b", "x" * 64, "default", "0"])
def test_valid_identifiers(name):
    assert c.validate_id(name) == name
    assert c.tracker_hand_key(name, name) == f"papac/{name}/tracker/{name}/hand"


@pytest.mark.parametrize("name", ["", "x" * 65, "a/b", "*", "**", "a*", "$x", "a?", "a#b", "a b", "é", "a\n", None, 3])
def test_invalid_identifiers(name):
    with pytest.raises(c.InvalidIdentifier):
        c.validate_id(name)
    with pytest.raises(c.InvalidIdentifier):
        c.agent_setpoint_key("t", name)
    with pytest.raises(c.InvalidIdentifier):
        c.task_state_key(name)


def test_builders_and_parse_key():
    built = {
        Kind.TRACKER_HAND: c.tracker_hand_key("t1", "human"),
        Kind.TASK_STATE: c.task_state_key("t1"),
        Kind.TASK_LAYOUT: c.task_layout_key("t1"),
        Kind.TASK_EVENTS: c.task_events_key("t1"),
        Kind.TASK_CONTROL: c.task_control_key("t1"),
        Kind.AGENT_SETPOINT: c.agent_setpoint_key("t1", "papac"),
        Kind.AGENT_STATE: c.agent_state_key("t1", "papac"),
        Kind.HAND_ACTUAL: c.hand_actual_key("t1", "papac"),
        Kind.BRIDGE_STATE: c.bridge_state_key("t1", "arm"),
        Kind.BRIDGE_COMMAND: c.bridge_command_key("t1", "arm"),
        Kind.NODE_STATUS: c.node_status_key("t1", "task", "table"),
        Kind.ALIVE: c.alive_key("t1", "agent", "papac"),
    }
    assert set(built) == set(REGISTRY)
    for kind, key in built.items():
        assert key.startswith("papac/t1/")
        parsed = c.parse_key(key)
        assert parsed is not None and parsed[0] == kind and parsed[1]["table"] == "t1"
        assert c.key_for(kind, **parsed[1]) == key
    assert c.parse_key("papac/t1/alive/robot/x") is None
    assert c.parse_key("papac/t1/tracker/*/hand") is None
    assert c.parse_key("papac/t1/task/state/extra") is None
    assert c.key_pattern(Kind.TRACKER_HAND, "t1") == "papac/t1/tracker/*/hand"
    assert c.key_pattern(Kind.ALIVE, "t1", role="agent") == "papac/t1/alive/agent/*"
    with pytest.raises(c.InvalidIdentifier):
        c.key_for(Kind.TRACKER_HAND, "t1", actor="*")
    with pytest.raises(c.InvalidIdentifier):
        c.key_pattern(Kind.TRACKER_HAND, "*")
    assert c.table_keys("t1") == "papac/t1/**"
    with pytest.raises(c.InvalidIdentifier):
        c.alive_key("t1", "robot", "x")
    with pytest.raises(TypeError):
        c.key_for(Kind.TRACKER_HAND, "t1")


def test_docs_list_exactly_the_registry_keys():
    text = DOCS.read_text()
    documented = set(re.findall(r"`(papac/<table>/[^`]*)`", text))
    registry = {s.pattern for s in REGISTRY.values()}
    assert registry - documented == set(), "keys missing from docs/keys.md"
    assert documented - registry == set(), "docs/keys.md documents keys not in the registry"


def test_docs_embed_the_generated_tables():
    text = DOCS.read_text()
    m = re.search(r"<!-- BEGIN GENERATED: keys -->\n(.*)\n<!-- END GENERATED: keys -->", text, re.S)
    assert m is not None, "docs/keys.md lacks the generated block markers"
    assert m.group(1) == c.markdown_keys(), (
        "docs/keys.md is stale: replace the generated block with "
        "`python -c 'from papac_net.wire.contract import markdown_keys; print(markdown_keys())'`"
    )
