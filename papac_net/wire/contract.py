"""The wire contract: every Zenoh key papac-net uses, who publishes it, and its payload.

This module is the one place the contract lives.  It is declarative: key patterns,
field types and limits are data here; :mod:`papac_net.wire.codec` compiles them into
the encoder and the strict decoder, and :func:`markdown_keys` renders them into
docs/keys.md (a test keeps the two identical).

Frame (every position on the wire): the table frame, metres.  x along the table's
length, origin at its centre; y across, 0 at side A's edge, 0.836 at side B's; z up
from the table top.  Velocities m/s, accelerations m/s^2, times s.

Every payload is a msgpack map carrying ``v`` (schema version, :data:`SCHEMA_VERSION`),
``t`` (the sender's wall clock, ``time.time()``, s: for logs and latency only) and
``seq`` (per-publisher counter, increasing from 0).  Receivers judge staleness by their
own arrival clock, never by ``t``: the hosts' clocks may disagree.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from enum import StrEnum

SCHEMA_VERSION = 1
ROOT = "papac"

#: Identifiers (table, actor, agent/bridge id, liveliness id) are one key chunk each.
#: The character set excludes every Zenoh key-expression metacharacter
#: ('/', '*', '$', '?', '#') so an identifier can never widen or split a key.
ID_RE = re.compile(r"[A-Za-z0-9_-]{1,64}\Z")

#: Per-component bounds, m, m/s, m/s^2.  Far beyond anything a table-top arm does, so
#: only garbage (unit errors, uninitialised memory, overflow) hits them.
POS_LIMIT_M = 10.0
VEL_LIMIT_MS = 50.0
ACC_LIMIT_MS2 = 1000.0
#: Bound on dimensionless model variables (x_s, x_p, alpha_*).
SCALAR_LIMIT = 1e6
#: ``t`` must be a plausible Unix time (s): positive and before the year 5138.
T_MAX_S = 1e11
UINT64_MAX = 2**64 - 1
INT32_MAX = 2**31 - 1

#: Payload size limits (bytes of msgpack), checked before parsing.
SMALL_MAX_BYTES = 4 * 1024
LARGE_MAX_BYTES = 64 * 1024

#: Wire-level sanity bound on the number of targets (a target index is < this).  The real
#: count is the layout's (``len(Layout.target_y)``): the task publishes indices below it,
#: and every consumer refuses (and counts) an index outside the layout it loaded.
MAX_TARGETS = 64
ROLES = ("task", "agent", "tracker", "bridge", "demo", "viewer")
SIDES = ("A", "B")


class InvalidIdentifier(ValueError):
    """A table/actor/id name that is not ``[A-Za-z0-9_-]{1,64}``."""


def validate_id(value: str, what: str = "identifier") -> str:
    """Return ``value`` if it is a valid identifier, else raise :class:`InvalidIdentifier`."""
    if not isinstance(value, str) or ID_RE.match(value) is None:
        raise InvalidIdentifier(f"{what} must match [A-Za-z0-9_-]{{1,64}}, got {value!r}")
    return value


# ---------------------------------------------------------------------------
# Field types: plain data, compiled by codec.py.


@dataclass(frozen=True)
class Float:
    """A finite number in [lo, hi]; ints are accepted and become floats, bools are not."""

    lo: float
    hi: float
    unit: str = ""


@dataclass(frozen=True)
class Int:
    """An integer in [lo, hi] (bool is not an int here)."""

    lo: int
    hi: int


@dataclass(frozen=True)
class Bool:
    """true or false."""


@dataclass(frozen=True)
class Choice:
    """A string from a fixed set."""

    options: tuple[str, ...]


@dataclass(frozen=True)
class Ident:
    """An identifier string (:data:`ID_RE`)."""


@dataclass(frozen=True)
class Text:
    """Any string of at most ``max_len`` characters."""

    max_len: int


@dataclass(frozen=True)
class Vec:
    """A list of exactly ``n`` finite numbers, each within ±``limit``."""

    n: int
    limit: float
    unit: str


@dataclass(frozen=True)
class Struct:
    """A nested map with known fields."""

    fields: tuple[Field, ...]


@dataclass(frozen=True)
class MapOf:
    """A map from ``key`` strings to ``value`` with at most ``max_items`` entries."""

    key: Ident | Text
    value: FieldType
    max_items: int


@dataclass(frozen=True)
class Open:
    """Any msgpack tree of nil/bool/int/float/str/list/map (string keys), finite floats,
    nesting at most ``max_depth`` deep."""

    max_depth: int = 8


FieldType = Float | Int | Bool | Choice | Ident | Text | Vec | Struct | MapOf | Open


@dataclass(frozen=True)
class Field:
    """One map entry.

    ``required=False``: may be absent (decodes to ``UNSET``; encode leaves it out when
    given None), but nil is refused.  ``nullable=True``: must be present, may be nil
    (decodes to None).  A field is never both.
    """

    name: str
    type: FieldType
    doc: str
    required: bool = True
    nullable: bool = False


def _pos(n: int = 3) -> Vec:
    return Vec(n, POS_LIMIT_M, "m")


VEL = Vec(3, VEL_LIMIT_MS, "m/s")
ACC = Vec(3, ACC_LIMIT_MS2, "m/s^2")
SCALAR = Float(-SCALAR_LIMIT, SCALAR_LIMIT)
COUNT = Int(0, UINT64_MAX)

#: Fields every payload starts with.  ``v`` is checked first and on its own (a payload
#: of another version is "version", not a list of missing fields).
HEADER = (
    Field("v", Int(SCHEMA_VERSION, SCHEMA_VERSION), f"schema version, always {SCHEMA_VERSION}"),
    Field("t", Float(0.0, T_MAX_S, "s"), "sender wall clock, time.time() (logs, latency; not staleness)"),
    Field("seq", COUNT, "per-publisher sequence number, +1 per message, from 0 at publisher start"),
)


# ---------------------------------------------------------------------------
# The keys.


class Kind(StrEnum):
    """One entry of the registry; the name :func:`codec.encode`/`decode` take."""

    TRACKER_HAND = "tracker_hand"
    TASK_STATE = "task_state"
    TASK_LAYOUT = "task_layout"
    TASK_EVENTS = "task_events"
    TASK_CONTROL = "task_control"
    AGENT_SETPOINT = "agent_setpoint"
    AGENT_STATE = "agent_state"
    HAND_ACTUAL = "hand_actual"
    BRIDGE_STATE = "bridge_state"
    BRIDGE_COMMAND = "bridge_command"
    NODE_STATUS = "node_status"
    ALIVE = "alive"


@dataclass(frozen=True)
class KeySpec:
    """A key of the contract.

    ``pattern`` is written with ``<param>`` placeholders, as in docs/keys.md.
    ``style`` is "pub/sub", "queryable" or "liveliness" (no payload).
    ``fields`` excludes the common header (v, t, seq); ``open_fields`` means further
    entries are free-form (:class:`Open`) rather than ignored.
    """

    kind: Kind
    pattern: str
    style: str
    publisher: str
    rate: str
    description: str
    fields: tuple[Field, ...] = ()
    max_bytes: int = SMALL_MAX_BYTES
    open_fields: bool = False

    @property
    def params(self) -> tuple[str, ...]:
        """Placeholder names in key order, ``table`` first."""
        return tuple(re.findall(r"<([a-z_]+)>", self.pattern))

    @property
    def has_payload(self) -> bool:
        return self.style != "liveliness"


_DISC = Struct(
    (
        Field("p", _pos(), "disc centre [x, y, z]"),
        Field("holder", Ident(), "actor holding it, nil when free", nullable=True),
        Field("passed_by", Ident(), "actor who released it in a pass, nil otherwise", nullable=True),
    )
)
_TARGET = Struct(
    (
        Field("index", Int(0, MAX_TARGETS - 1), f"target number, below the layout's count (at most {MAX_TARGETS})"),
        Field("p", _pos(2), "target centre [x, y]"),
    )
)

REGISTRY: dict[Kind, KeySpec] = {
    s.kind: s
    for s in (
        KeySpec(
            Kind.TRACKER_HAND,
            "papac/<table>/tracker/<actor>/hand",
            "pub/sub",
            "tracker bridge",
            "tracker's rate (sim 120 Hz; up to 1 kHz)",
            "One hand sample of one actor, as measured.",
            (
                Field("p", _pos(), "hand position [x, y, z]"),
                Field("vel", VEL, "hand velocity [vx, vy, vz], if the tracker estimates it", required=False),
            ),
        ),
        KeySpec(
            Kind.TASK_STATE,
            "papac/<table>/task/state",
            "pub/sub",
            "task node",
            "60 Hz and on every change",
            "The authoritative task state.  disc and target are nil while no disc is on the table.",
            (
                Field("trial", Int(-1, INT32_MAX), "current (or last) trial index, 0-based; -1 before the first"),
                Field("block", Int(-1, INT32_MAX), "current block index, 0-based; -1 before the first"),
                Field("phase", Choice(("idle", "free", "held", "done")), "task phase"),
                Field("disc", _DISC, "the disc", nullable=True),
                Field("target", _TARGET, "the current trial's target", nullable=True),
                Field("sides", MapOf(Ident(), Choice(SIDES), 16), "side each actor stands on"),
                Field("trials_completed", Int(0, INT32_MAX), "trials finished so far"),
                Field("trials_total", Int(0, INT32_MAX), "trials in the session"),
                Field(
                    "received",
                    Bool(),
                    "the holder got the disc by a pass (it carries it, never passes back)",
                    required=False,
                ),
                Field(
                    "hands",
                    MapOf(Ident(), _pos(), 16),
                    "each actor's hand as the task last saw it [x, y, z]; a restarted agent re-anchors here",
                    required=False,
                ),
            ),
            max_bytes=LARGE_MAX_BYTES,
        ),
        KeySpec(
            Kind.TASK_LAYOUT,
            "papac/<table>/task/layout",
            "queryable",
            "task node",
            "on query",
            "The table layout (table size, targets, disc spawn region, rest centres, pass "
            "cluster centres, ...).  Open-ended: any entries beyond the header, validated "
            "generically (string keys, finite numbers, bounded depth).",
            max_bytes=LARGE_MAX_BYTES,
            open_fields=True,
        ),
        KeySpec(
            Kind.TASK_EVENTS,
            "papac/<table>/task/events",
            "pub/sub",
            "task node",
            "on event",
            "Something happened on the table.",
            (
                Field(
                    "kind",
                    Choice(
                        (
                            "block_start",
                            "trial_start",
                            "pick",
                            "pass",
                            "complete",
                            "abandon",
                            "session_end",
                            "paused",
                            "resumed",
                            "aborted",
                        )
                    ),
                    "what happened (paused, resumed, aborted: a task/control command obeyed)",
                ),
                Field("trial", Int(-1, INT32_MAX), "trial index it happened in"),
                Field(
                    "actor",
                    Ident(),
                    "actor involved (for paused, resumed, aborted: the command's `by`), nil if none",
                    nullable=True,
                ),
                Field("p", _pos(), "where (disc centre [x, y, z]), if it has a place", required=False),
            ),
        ),
        KeySpec(
            Kind.TASK_CONTROL,
            "papac/<table>/task/control",
            "pub/sub",
            "experimenter (papac ctl, the web view)",
            "on command",
            "An experimenter's command to the task node, obeyed between trials (a running trial "
            "finishes first) and acknowledged on task/events with the command's `by` as actor.",
            (
                Field("command", Choice(("pause", "resume", "abort")), "what to do"),
                Field("by", Ident(), "who sends it (echoed in the acknowledgement)"),
                Field(
                    "note", Text(256), 'why, for the task\'s log (e.g. "participant asked for a break")', required=False
                ),
            ),
        ),
        KeySpec(
            Kind.AGENT_SETPOINT,
            "papac/<table>/agent/<id>/setpoint",
            "pub/sub",
            "agent node",
            "120 Hz default, up to 1 kHz",
            "Where the agent wants its hand now.",
            (
                Field("p", _pos(), "hand position setpoint [x, y, z]"),
                Field("vel", VEL, "hand velocity setpoint [vx, vy, vz]"),
                Field(
                    "src_seq",
                    Int(-1, UINT64_MAX),
                    "seq of the tracker_hand sample it was computed from, -1 if none (latency benchmark)",
                ),
            ),
        ),
        KeySpec(
            Kind.AGENT_STATE,
            "papac/<table>/agent/<id>/state",
            "pub/sub",
            "agent node",
            "~30 Hz",
            "The agent's decision variables, for monitoring and logs.",
            (
                Field("goal", Choice(("rest", "pickup", "target", "pass")), "current goal"),
                Field("x_s", SCALAR, "pick decision state (eq 8): < 0 pick the disc up, > 0 leave it"),
                Field("x_p", SCALAR, "pass decision state (eq 8): < 0 carry it alone, > 0 pass it"),
                Field("alpha_s", SCALAR, "pick control parameter driving x_s (eq 9)"),
                Field("alpha_p", SCALAR, "pass control parameter driving x_p (eq 10)"),
                Field("coactor_present", Bool(), "the co-actor's tracker liveliness token is up"),
                Field("coactor_fresh", Bool(), "a co-actor hand sample arrived recently (arrival clock)"),
                Field("rejected", MapOf(Text(256), COUNT, 64), "rejected payloads so far, per key"),
            ),
            max_bytes=LARGE_MAX_BYTES,
        ),
        KeySpec(
            Kind.HAND_ACTUAL,
            "papac/<table>/hand/<id>/actual",
            "pub/sub",
            "whatever moves the agent's hand (sim, motion bridge)",
            "the mover's rate",
            "The actual position of the agent's hand.",
            (
                Field("p", _pos(), "hand position [x, y, z]"),
                Field("vel", VEL, "hand velocity [vx, vy, vz], if known", required=False),
            ),
        ),
        KeySpec(
            Kind.BRIDGE_STATE,
            "papac/<table>/bridge/<id>/state",
            "pub/sub",
            "motion bridge",
            "the bridge's rate (added by the motion bridge)",
            "Safety state of the motion bridge.",
            (
                Field("mode", Choice(("tracking", "slowed", "protective_stop", "watchdog_stop")), "bridge mode"),
                Field("separation_m", Float(0.0, 1000.0, "m"), "current human-robot separation"),
                Field("s_p_m", Float(0.0, 1000.0, "m"), "protective separation distance required now"),
                Field("v_scale", Float(0.0, 1.0), "speed scaling applied, 0..1"),
                Field(
                    "counters",
                    MapOf(Text(64), COUNT, 64),
                    "event counters (stops, rejections, ...); the agent reads relocations and workspace_brakes",
                ),
                Field(
                    "held",
                    Bool(),
                    "the bridge is holding the hand back from the setpoint (stopped, or slowed "
                    "and lagging); the agent re-anchors to the actual hand",
                    required=False,
                ),
                Field(
                    "keep_out",
                    Struct(
                        (
                            Field("centre", _pos(2), "[x, y] of the disc's centre (the arm's base axis)"),
                            Field("radius", Float(0.001, 2.0, "m"), "the disc's radius"),
                            Field(
                                "tail",
                                Vec(2, 1.0, ""),
                                "unit [x, y] from the centre toward the arm's edge: no passing that side",
                            ),
                        )
                    ),
                    "where the arm's tool point cannot go near its own base, for the agent to steer round "
                    "(papac_net/model/keepout.py); absent for a driver with no body (the avatar)",
                    required=False,
                ),
                Field(
                    "joint_limits",
                    MapOf(Text(32), Vec(3, 1e5, ""), 16),
                    "with joint-space smoothing: per joint name, the limits its commands keep, [velocity rad/s, "
                    "acceleration rad/s^2, jerk rad/s^3] (the braking ones where higher); absent otherwise",
                    required=False,
                ),
            ),
            max_bytes=LARGE_MAX_BYTES,
        ),
        KeySpec(
            Kind.BRIDGE_COMMAND,
            "papac/<table>/bridge/<id>/command",
            "pub/sub",
            "motion bridge",
            "the bridge's control rate (added by the motion bridge)",
            "The smoothed, limited command the bridge sends to the arm.",
            (
                Field("p", _pos(), "commanded position [x, y, z]"),
                Field("vel", VEL, "commanded velocity [vx, vy, vz]"),
                Field("acc", ACC, "commanded acceleration [ax, ay, az]"),
                Field(
                    "joints",
                    MapOf(Text(32), Vec(3, 1e5, ""), 16),
                    "with joint-space smoothing (an arm driver): per joint name, [q rad, qd rad/s, qdd rad/s^2] "
                    "of the joint command whose forward kinematics p, vel and acc are",
                    required=False,
                ),
            ),
        ),
        KeySpec(
            Kind.NODE_STATUS,
            "papac/<table>/status/<role>/<id>",
            "pub/sub",
            "every node, for itself",
            "1 Hz",
            "Health of one node: what it accepted, rejected and failed on, per key, since it started.",
            (
                Field("accepted", MapOf(Text(256), COUNT, 64), "accepted payloads so far, per key"),
                Field(
                    "rejected", MapOf(Text(256), COUNT, 64), "rejected payloads so far, per key (broke the contract)"
                ),
                Field(
                    "errors",
                    MapOf(Text(256), COUNT, 64),
                    "payloads that passed decoding but made the node's handler raise, per key (a bug; logged "
                    "at most once a second)",
                ),
                Field("uptime_s", Float(0.0, T_MAX_S, "s"), "time since the node started"),
            ),
            max_bytes=LARGE_MAX_BYTES,
        ),
        KeySpec(
            Kind.ALIVE,
            "papac/<table>/alive/<role>/<id>",
            "liveliness",
            "every node, for itself",
            "token held while the node runs",
            f"Liveliness token; role is one of {', '.join(ROLES)}.  No payload: subscribers "
            "see PUT when it appears and DELETE when its session ends or is lost.",
        ),
    )
}


# ---------------------------------------------------------------------------
# Key builders.

_WILD = "*"


def _build(kind: Kind | str, table: str, params: dict[str, str], wildcard: bool) -> str:
    spec = REGISTRY[Kind(kind)]
    names = spec.params[1:]
    if set(params) != set(names):
        raise TypeError(f"{spec.kind}: needs {', '.join(names) or 'no parameters'}, got {sorted(params)}")
    values = {"table": validate_id(table, "table")}
    for name, value in params.items():
        if wildcard and value == _WILD:
            values[name] = value
        elif name == "role":
            if value not in ROLES:
                raise InvalidIdentifier(f"role must be one of {ROLES}, got {value!r}")
            values[name] = value
        else:
            values[name] = validate_id(value, name)
    return re.sub(r"<([a-z_]+)>", lambda m: values[m.group(1)], spec.pattern)


def key_for(kind: Kind | str, table: str, **params: str) -> str:
    """The concrete key of ``kind`` on ``table``; every placeholder must be given and
    valid (see :func:`validate_id`; ``role`` one of :data:`ROLES`)."""
    return _build(kind, table, params, wildcard=False)


def key_pattern(kind: Kind | str, table: str, **params: str) -> str:
    """A subscription pattern for ``kind`` on ``table``: placeholders not given (or
    given as ``"*"``) match any one chunk, e.g. ``papac/t1/tracker/*/hand``."""
    spec = REGISTRY[Kind(kind)]
    full = {name: params.get(name, _WILD) for name in spec.params[1:]}
    if set(params) - set(full):
        raise TypeError(f"{spec.kind}: no parameter(s) {sorted(set(params) - set(full))}")
    return _build(kind, table, full, wildcard=True)


def tracker_hand_key(table: str, actor: str) -> str:
    """``papac/<table>/tracker/<actor>/hand``."""
    return key_for(Kind.TRACKER_HAND, table, actor=actor)


def task_state_key(table: str) -> str:
    """``papac/<table>/task/state``."""
    return key_for(Kind.TASK_STATE, table)


def task_layout_key(table: str) -> str:
    """``papac/<table>/task/layout`` (queryable)."""
    return key_for(Kind.TASK_LAYOUT, table)


def task_events_key(table: str) -> str:
    """``papac/<table>/task/events``."""
    return key_for(Kind.TASK_EVENTS, table)


def task_control_key(table: str) -> str:
    """``papac/<table>/task/control``."""
    return key_for(Kind.TASK_CONTROL, table)


def agent_setpoint_key(table: str, id: str) -> str:
    """``papac/<table>/agent/<id>/setpoint``."""
    return key_for(Kind.AGENT_SETPOINT, table, id=id)


def agent_state_key(table: str, id: str) -> str:
    """``papac/<table>/agent/<id>/state``."""
    return key_for(Kind.AGENT_STATE, table, id=id)


def hand_actual_key(table: str, id: str) -> str:
    """``papac/<table>/hand/<id>/actual``."""
    return key_for(Kind.HAND_ACTUAL, table, id=id)


def bridge_state_key(table: str, id: str) -> str:
    """``papac/<table>/bridge/<id>/state``."""
    return key_for(Kind.BRIDGE_STATE, table, id=id)


def bridge_command_key(table: str, id: str) -> str:
    """``papac/<table>/bridge/<id>/command``."""
    return key_for(Kind.BRIDGE_COMMAND, table, id=id)


def node_status_key(table: str, role: str, id: str) -> str:
    """``papac/<table>/status/<role>/<id>``."""
    return key_for(Kind.NODE_STATUS, table, role=role, id=id)


def alive_key(table: str, role: str, id: str) -> str:
    """``papac/<table>/alive/<role>/<id>`` (liveliness token)."""
    return key_for(Kind.ALIVE, table, role=role, id=id)


def table_keys(table: str) -> str:
    """``papac/<table>/**``: everything on one table."""
    return f"{ROOT}/{validate_id(table, 'table')}/**"


def _compile_patterns() -> list[tuple[Kind, re.Pattern[str]]]:
    out = []
    for spec in REGISTRY.values():
        rx = re.sub(r"<([a-z_]+)>", r"(?P<\1>[A-Za-z0-9_-]{1,64})", re.escape(spec.pattern))
        out.append((spec.kind, re.compile(rx + r"\Z")))
    return out


_PARSE = _compile_patterns()


def parse_key(key: str) -> tuple[Kind, dict[str, str]] | None:
    """Which registry entry a concrete key is, with its parameters; None if none.

    For wildcard subscribers: ``parse_key("papac/t1/tracker/A/hand")`` ->
    ``(Kind.TRACKER_HAND, {"table": "t1", "actor": "A"})``.
    """
    for kind, rx in _PARSE:
        m = rx.match(key)
        if m is not None:
            params = m.groupdict()
            if "role" in params and params["role"] not in ROLES:
                return None
            return kind, params
    return None


# ---------------------------------------------------------------------------
# Documentation (docs/keys.md embeds this; tests/test_wire_contract.py compares).


def type_text(ft: FieldType) -> str:
    """A short human description of a field type, for docs/keys.md."""
    if isinstance(ft, Float):
        unit = f" {ft.unit}" if ft.unit else ""
        return f"float{unit}, {ft.lo:g}..{ft.hi:g}"
    if isinstance(ft, Int):
        if ft.lo == ft.hi:
            return f"int, = {ft.lo}"
        hi = {UINT64_MAX: "2^64-1", INT32_MAX: "2^31-1"}.get(ft.hi, str(ft.hi))
        return f"int {ft.lo}..{hi}"
    if isinstance(ft, Bool):
        return "bool"
    if isinstance(ft, Choice):
        return "str: " + " \\| ".join(f'"{o}"' for o in ft.options)
    if isinstance(ft, Ident):
        return "id str"
    if isinstance(ft, Text):
        return f"str (<= {ft.max_len} chars)"
    if isinstance(ft, Vec):
        return f"float[{ft.n}] {ft.unit}, \\|each\\| <= {ft.limit:g}"
    if isinstance(ft, Struct):
        return "map {" + ", ".join(f.name for f in ft.fields) + "}"
    if isinstance(ft, MapOf):
        return f"map {type_text(ft.key)} -> {type_text(ft.value)} (<= {ft.max_items} entries)"
    if isinstance(ft, Open):
        return f"any (depth <= {ft.max_depth})"
    raise TypeError(ft)


def _field_rows(fields: tuple[Field, ...], prefix: str = "") -> list[str]:
    rows = []
    for f in fields:
        flags = "required" if f.required and not f.nullable else ("nullable" if f.nullable else "optional")
        rows.append(f"| `{prefix}{f.name}` | {type_text(f.type)} | {flags} | {f.doc} |")
        if isinstance(f.type, Struct):
            rows += _field_rows(f.type.fields, f"{prefix}{f.name}.")
    return rows


def markdown_keys() -> str:
    """The generated part of docs/keys.md: the key table and one field table per key."""
    out = ["| key expression | kind | style | publisher | rate | max payload |", "|---|---|---|---|---|---|"]
    for s in REGISTRY.values():
        size = f"{s.max_bytes // 1024} KiB" if s.has_payload else "-"
        out.append(f"| `{s.pattern}` | `{s.kind}` | {s.style} | {s.publisher} | {s.rate} | {size} |")
    for s in REGISTRY.values():
        out += ["", f"### `{s.pattern}`", "", s.description]
        if not s.has_payload:
            continue
        out += ["", "| field | type | presence | meaning |", "|---|---|---|---|"]
        out += _field_rows(HEADER + s.fields)
        if s.open_fields:
            out.append(f"| *any other* | {type_text(Open())} | optional | layout content, free-form |")
    return "\n".join(out)


# ---------------------------------------------------------------------------
# Who may publish what (papac_net/secure/acl.py generates the router's access control
# from this, docs/deploy.md).

#: The roles that may publish each kind, each only for itself: every key parameter but
#: the table is the publishing node's own (``tracker/<its id>/hand``,
#: ``status/<its role>/<its id>``); the task's keys have none.  For the layout
#: queryable, "publish" is declaring it and replying.  ``demo`` is the experimenter
#: (``papac ctl``, a demo's supervisor); ``viewer`` (osc-out, a recorder) publishes only
#: its own status and liveliness.
PUBLISHERS: dict[Kind, tuple[str, ...]] = {
    Kind.TRACKER_HAND: ("tracker",),
    Kind.TASK_STATE: ("task",),
    Kind.TASK_LAYOUT: ("task",),
    Kind.TASK_EVENTS: ("task",),
    Kind.TASK_CONTROL: ("demo",),
    Kind.AGENT_SETPOINT: ("agent",),
    Kind.AGENT_STATE: ("agent",),
    # Whatever moves the agent's hand: its motion bridge, or, with none, the agent itself
    # (it moves its simulated hand).  One of them, never both: see MOVER_KINDS.
    Kind.HAND_ACTUAL: ("bridge", "agent"),
    Kind.BRIDGE_STATE: ("bridge",),
    Kind.BRIDGE_COMMAND: ("bridge",),
    Kind.NODE_STATUS: ROLES,
    Kind.ALIVE: ROLES,
}

#: Kinds with one publisher per id: the first role of PUBLISHERS[kind] that the
#: deployment has a node of for that id (a bridge ``papac`` takes ``hand/papac/actual``
#: from agent ``papac``).
MOVER_KINDS: frozenset[Kind] = frozenset({Kind.HAND_ACTUAL})
