"""Encode and strictly decode the payloads of :mod:`papac_net.wire.contract`.

- :func:`decode` returns one typed, immutable message per kind (:data:`MESSAGE_TYPES`,
  msgspec Structs generated from the contract): attribute access (``msg.p``), vectors as
  tuples of floats, an optional field that was absent is :data:`UNSET` (the explicit
  "absent"; it is falsy), a nullable field that was nil is None.  nil is refused
  wherever the contract does not say nullable.  Unknown fields are dropped: within one
  schema version a newer sender may add optional fields, and older receivers must keep
  working (see docs/keys.md, "Versioning").  Every failure is a :class:`WireError` with
  a ``reason`` code; nothing else escapes.
- :func:`encode` builds a msgpack payload, filling ``v`` (and ``t`` if omitted), and
  validates it by decoding it with the receiver's own decoder, so nothing we send is
  something we would reject.  It is lenient about *Python* types (tuples, numpy arrays
  and scalars are converted) but strict about *names*: an unknown field is an error,
  because at the sender it is a typo.
- :class:`Inbox` wraps decode for nodes: it never raises, counts rejections per key and
  reason, counts callbacks that raise on accepted input (``errors``: a bug, never
  expected), logs each at most once per second per key and remembers arrival times (the
  staleness clock).
- :class:`Outbox` owns a publisher's ``seq`` counter.

Decoding runs at up to 1 kHz per key in Python, so parsing and validation are msgspec's
(compiled code, one decoder per kind).  Only a rejected payload pays for a second look,
which turns msgspec's message into a :data:`REASONS` code.
"""

from __future__ import annotations

import logging
import math
import re
import threading
import time
from collections.abc import Callable
from typing import Annotated, Any, Literal

import msgpack
import msgspec
from msgspec import UNSET, UnsetType

from papac_net.wire.contract import (
    HEADER,
    ID_RE,
    REGISTRY,
    SCHEMA_VERSION,
    Bool,
    Choice,
    Field,
    FieldType,
    Float,
    Ident,
    Int,
    Kind,
    MapOf,
    Open,
    Struct,
    Text,
    Vec,
)

log = logging.getLogger("papac_net.wire")

#: Every reason a :class:`WireError` may carry.  "unknown_field" is raised by encode
#: only; "internal" is counted by :class:`Inbox` only (a bug, never expected).
REASONS = (
    "oversize",
    "not_msgpack",
    "not_map",
    "version",
    "missing",
    "type",
    "shape",
    "non_finite",
    "magnitude",
    "value",
    "unknown_field",
    "internal",
)

__all__ = [
    "MESSAGE_TYPES",
    "REASONS",
    "UNSET",
    "Guard",
    "Inbox",
    "Message",
    "Outbox",
    "UnsetType",
    "WireError",
    "decode",
    "encode",
    "message_type",
]


class WireError(ValueError):
    """A payload that breaks the contract.  ``reason`` is one of :data:`REASONS`."""

    def __init__(self, reason: str, detail: str = "", kind: str | None = None) -> None:
        super().__init__(reason, detail)
        self.reason, self.detail, self.kind = reason, detail, kind

    def __str__(self) -> str:
        head = f"{self.kind or '?'}: {self.reason}"
        return f"{head}: {self.detail}" if self.detail else head


# ---------------------------------------------------------------------------
# Message types, generated from the contract.

#: msgspec's ``le`` must fit an int64; a msgpack int never exceeds uint64, so a bound at
#: or above 2^63 is left to the format itself.
_INT64_MAX = 2**63 - 1

Message = msgspec.Struct
"""The base of every decoded message (a frozen msgspec Struct)."""


def _camel(*parts: str) -> str:
    return "".join(w.capitalize() for p in parts for w in p.split("_"))


def _annotation(ft: FieldType, name: str) -> Any:
    if isinstance(ft, Float):
        return Annotated[float, msgspec.Meta(ge=ft.lo, le=ft.hi)]
    if isinstance(ft, Int):
        if ft.hi > _INT64_MAX:
            return Annotated[int, msgspec.Meta(ge=ft.lo)]
        return Annotated[int, msgspec.Meta(ge=ft.lo, le=ft.hi)]
    if isinstance(ft, Bool):
        return bool
    if isinstance(ft, Choice):
        return Literal[ft.options]  # type: ignore[valid-type]
    if isinstance(ft, Ident):
        return Annotated[str, msgspec.Meta(pattern="^" + ID_RE.pattern)]  # msgspec searches
    if isinstance(ft, Text):
        return Annotated[str, msgspec.Meta(max_length=ft.max_len)]
    if isinstance(ft, Vec):
        elem = Annotated[float, msgspec.Meta(ge=-ft.limit, le=ft.limit)]
        return tuple[(elem,) * ft.n]  # type: ignore[misc]
    if isinstance(ft, Struct):
        return _struct_type(name, ft.fields)
    if isinstance(ft, MapOf):
        return Annotated[
            dict[_annotation(ft.key, name), _annotation(ft.value, name)],  # type: ignore[misc]
            msgspec.Meta(max_length=ft.max_items),
        ]
    if isinstance(ft, Open):
        return Any
    raise TypeError(f"no wire type for {ft!r}")


def _struct_type(name: str, fields: tuple[Field, ...]) -> type[msgspec.Struct]:
    spec: list[tuple[Any, ...]] = []
    for f in fields:
        if f.nullable and not f.required:
            raise TypeError(f"{name}.{f.name}: a field is optional or nullable, never both")
        ann = _annotation(f.type, _camel(name, f.name))
        if f.nullable:
            spec.append((f.name, ann | None))  # must be present; nil allowed
        elif f.required:
            spec.append((f.name, ann))
        else:
            spec.append((f.name, ann | UnsetType, UNSET))  # may be absent; nil refused
    return msgspec.defstruct(name, spec, kw_only=True, frozen=True, gc=False, module=__name__)


class TaskLayout(msgspec.Struct, kw_only=True, frozen=True, gc=False):
    """A decoded ``task/layout`` reply: the header and the open-ended ``content``."""

    v: int
    t: float
    seq: int
    content: dict[str, Any]


def _message_type(kind: Kind) -> type[msgspec.Struct]:
    spec = REGISTRY[kind]
    if spec.open_fields:
        return TaskLayout
    return _struct_type(_camel(kind), HEADER + spec.fields)


#: The decoded type of every payload kind (``MESSAGE_TYPES[Kind.TRACKER_HAND]`` is
#: ``TrackerHand``, with fields v, t, seq, p, vel).
MESSAGE_TYPES: dict[Kind, type[msgspec.Struct]] = {k: _message_type(k) for k, s in REGISTRY.items() if s.has_payload}


def message_type(kind: Kind | str) -> type[msgspec.Struct]:
    """The typed message class :func:`decode` returns for ``kind``."""
    try:
        return MESSAGE_TYPES[Kind(kind)]
    except (KeyError, ValueError):
        raise ValueError(f"no payload kind {kind!r}; kinds: {', '.join(MESSAGE_TYPES)}") from None


# ---------------------------------------------------------------------------
# Decode.

_Header = _struct_type("Header", HEADER)


class _KindCodec:
    __slots__ = ("kind", "max_bytes", "type", "decoder", "names", "nullable", "open")

    def __init__(self, kind: Kind) -> None:
        spec = REGISTRY[kind]
        self.kind, self.max_bytes, self.open = kind, spec.max_bytes, spec.open_fields
        self.type = MESSAGE_TYPES[kind]
        self.decoder = msgspec.msgpack.Decoder(self.type)
        fields = HEADER + spec.fields
        self.names = frozenset(f.name for f in fields)
        self.nullable = frozenset(f.name for f in fields if f.nullable)


_CODECS: dict[str, _KindCodec] = {k: _KindCodec(k) for k in MESSAGE_TYPES}
_unpackb = msgpack.unpackb
_DecodeError, _ValidationError = msgspec.DecodeError, msgspec.ValidationError


def _codec(kind: str) -> _KindCodec:
    try:
        return _CODECS[kind]
    except KeyError:
        raise ValueError(f"no payload kind {kind!r}; kinds: {', '.join(_CODECS)}") from None


def _as_bytes(payload: Any) -> bytes:
    if isinstance(payload, (bytes, bytearray, memoryview)):
        return payload  # type: ignore[return-value]
    to_bytes = getattr(payload, "to_bytes", None)  # zenoh.ZBytes
    if to_bytes is not None:
        return to_bytes()
    raise WireError("not_msgpack", f"payload is a {type(payload).__name__}, not bytes")


def decode(kind: Kind | str, payload: Any) -> Any:
    """Strictly decode one ``kind`` payload (bytes, or a zenoh ZBytes).

    Returns the kind's typed message (:func:`message_type`): every field of the kind as
    an attribute, absent optional fields :data:`UNSET`, vectors tuples of floats,
    unknown fields dropped.  Raises :class:`WireError` and nothing else.
    """
    codec = _codec(kind)
    if type(payload) is not bytes:
        payload = _as_bytes(payload)
    if len(payload) > codec.max_bytes:
        raise WireError("oversize", f"{len(payload)} bytes > {codec.max_bytes}", codec.kind)
    if codec.open:
        return _decode_open(codec, payload)
    try:
        return codec.decoder.decode(payload)
    except (_DecodeError, _ValidationError) as e:
        raise _diagnose(codec.kind, payload, e) from None


def _decode_open(codec: _KindCodec, payload: bytes) -> TaskLayout:
    obj = _unpack_checked(codec.kind, payload)
    try:
        head = msgspec.convert({k: obj[k] for k in ("v", "t", "seq") if k in obj}, _Header)
    except _ValidationError as e:
        raise _diagnose(codec.kind, payload, e) from None
    content = {}
    for k, val in obj.items():
        if type(k) is not str:
            raise WireError("type", f"payload key: expected a str, got {type(k).__name__}", codec.kind)
        if k not in codec.names:
            try:
                content[k] = _check_open(val, Open().max_depth, k)
            except WireError as e:
                e.kind = codec.kind
                raise
    return TaskLayout(v=head.v, t=head.t, seq=head.seq, content=content)


def _check_open(x: Any, depth: int, path: str) -> Any:
    tx = type(x)
    if tx is float:
        if not math.isfinite(x):
            raise WireError("non_finite", f"{path} = {x!r}")
        return x
    if x is None or tx is str or tx is int or tx is bool:
        return x
    if depth <= 0 and (tx is list or tx is dict):
        raise WireError("shape", f"{path}: nested too deep")
    if tx is list:
        return [_check_open(e, depth - 1, f"{path}[{i}]") for i, e in enumerate(x)]
    if tx is dict:
        out = {}
        for k, v in x.items():
            if type(k) is not str:
                raise WireError("type", f"{path} key: expected a str, got {type(k).__name__}")
            out[k] = _check_open(v, depth - 1, f"{path}.{k}" if path else k)
        return out
    raise WireError("type", f"{path}: expected nil/bool/int/float/str/list/map, got {tx.__name__}")


def _unpack_checked(kind: str, payload: bytes) -> dict[Any, Any]:
    """The payload as a map whose ``v`` is ours, or the WireError saying why not."""
    try:
        obj = _unpackb(payload, raw=False, strict_map_key=False)
    except RecursionError:
        raise WireError("shape", "nested too deep", kind) from None
    except Exception as e:  # msgpack raises a zoo (ValueError, ExtraData, TypeError, ...)
        raise WireError("not_msgpack", type(e).__name__, kind) from None
    if type(obj) is not dict:
        raise WireError("not_map", f"top level is a {type(obj).__name__}", kind)
    v = obj.get("v")
    if v != SCHEMA_VERSION or type(v) is not int:
        raise WireError("version", f"v = {v!r:.40}, this code speaks {SCHEMA_VERSION}", kind)
    return obj


_MSG_AT = re.compile(r"(?P<text>.*?)(?: - at (?P<where>.*))?\Z", re.S)
_BOUND = re.compile(r"Expected `\w+` (?:>=|<=|>|<) ")
_STEP = re.compile(r"\.([A-Za-z_]\w*)|\[(\d+)\]")


def _value_at(obj: Any, where: str) -> Any:
    # where is msgspec's "`$.p[2]`"; "`key` in `$.m`" and map values ("[...]") give None.
    m = re.fullmatch(r"`\$((?:\.[A-Za-z_]\w*|\[\d+\])*)`", where)
    if m is None:
        return None
    for name, index in _STEP.findall(m.group(1)):
        try:
            obj = obj[name] if name else obj[int(index)]
        except (KeyError, IndexError, TypeError):
            return None
    return obj


def _diagnose(kind: str, payload: bytes, err: Exception) -> WireError:
    """The :data:`REASONS` code for a payload msgspec refused (failure path only)."""
    try:
        obj = _unpack_checked(kind, payload)  # not_msgpack, not_map and version come first
    except WireError as e:
        return e
    m = _MSG_AT.match(str(err))
    text, where = (m.group("text"), m.group("where") or "") if m else (str(err), "")
    detail = f"{where.replace('`$.', '`')}: {text}" if where else text
    if not isinstance(err, _ValidationError):  # (a ValidationError is a DecodeError too)
        reason = "not_msgpack"
    elif text.startswith("Object missing required field"):
        reason = "missing"
    elif "of length" in text:
        reason = "shape"
    elif _BOUND.match(text):
        x = _value_at(obj, where)
        reason = "non_finite" if isinstance(x, float) and not math.isfinite(x) else "magnitude"
        if x is not None:
            detail += f", got {x!r:.40}"
    elif text.startswith("Invalid enum value") or "matching regex" in text:
        reason = "value"
    elif text.startswith("Expected"):
        reason = "type"
    else:
        reason = "value"
    return WireError(reason, detail, kind)


# ---------------------------------------------------------------------------
# Encode.


def _native(x: Any) -> Any:
    # msgpack's hook for what it cannot pack: numpy arrays and scalars become Python's.
    to_list = getattr(x, "tolist", None)
    if to_list is not None:
        return to_list()
    raise TypeError(f"cannot send a {type(x).__name__}")


_encode = msgspec.msgpack.Encoder(enc_hook=_native).encode


def _encode_typed(codec: _KindCodec, fields: dict[str, Any]) -> bytes | None:
    """The fast path: the kind's own Struct, encoded by msgspec; None where it does not
    apply (an open kind, a None meaning "leave out", a name or value the Struct refuses),
    so the generic path can say what is wrong."""
    if codec.open or any(val is None for val in fields.values()):
        return None
    try:
        return _encode(codec.type(v=SCHEMA_VERSION, **fields))
    except (TypeError, ValueError, OverflowError):
        return None


def _encode_generic(codec: _KindCodec, fields: dict[str, Any]) -> bytes:
    if not codec.open:
        extra = fields.keys() - codec.names
        if extra:
            raise WireError("unknown_field", ", ".join(sorted(map(str, extra))), codec.kind)
    body = {"v": SCHEMA_VERSION}
    nullable = codec.nullable
    for name, val in fields.items():
        # None leaves a field out, but is nil where nil is allowed: a nullable field,
        # or free-form content of an open kind.
        if val is not None or name in nullable or (codec.open and name not in codec.names):
            body[name] = val
    try:
        return _encode(body)
    except OverflowError as e:
        raise WireError("magnitude", str(e), codec.kind) from None
    except (TypeError, ValueError) as e:
        raise WireError("type", str(e), codec.kind) from None


def encode(kind: Kind | str, /, **fields: Any) -> bytes:
    """Encode one ``kind`` payload (msgpack bytes).

    ``seq`` is required; ``t`` defaults to ``time.time()`` (s); ``v`` is filled in.  A
    None leaves an optional field out (and is nil for a nullable one).  Vectors may be
    lists, tuples or numpy arrays.  Raises :class:`WireError` (with ``reason``) if the
    result would be rejected by :func:`decode`, or names an unknown field.
    """
    codec = _codec(kind)
    v = fields.pop("v", SCHEMA_VERSION)
    if v != SCHEMA_VERSION or type(v) is not int:
        raise WireError("version", f"v = {v!r}, this code speaks {SCHEMA_VERSION}", codec.kind)
    if fields.get("t") is None:
        fields["t"] = time.time()
    data = _encode_typed(codec, fields)
    if data is None:
        data = _encode_generic(codec, fields)
    if len(data) > codec.max_bytes:
        raise WireError("oversize", f"{len(data)} bytes > {codec.max_bytes}", codec.kind)
    if codec.open:
        _decode_open(codec, data)  # the receiver's own check
        return data
    try:
        codec.decoder.decode(data)  # the receiver's own check
    except (_DecodeError, _ValidationError) as e:
        raise _diagnose(codec.kind, data, e) from None
    return data


# ---------------------------------------------------------------------------
# Node helpers.


class _Counts:
    """Per-key counters with a rate-limited warning (rejections, callback errors)."""

    OTHER_KEYS = "<other keys>"

    def __init__(self, logger: logging.Logger, clock: Callable[[], float], interval: float, max_keys: int) -> None:
        self._log, self._clock, self._interval, self._max_keys = logger, clock, interval, max_keys
        self._lock = threading.Lock()
        self.by_key: dict[str, dict[str, int]] = {}
        self._last_log: dict[str, float] = {}
        self._suppressed: dict[str, int] = {}

    def add(self, key: str, reason: str, what: str, exc_info: BaseException | None = None, n: int = 1) -> None:
        now = self._clock()
        with self._lock:
            # Bounded because a wildcard subscription lets any peer invent new keys.
            k = key if key in self.by_key or len(self.by_key) < self._max_keys else self.OTHER_KEYS
            reasons = self.by_key.setdefault(k, {})
            reasons[reason] = reasons.get(reason, 0) + n
            last = self._last_log.get(k)
            if last is not None and now - last < self._interval:
                self._suppressed[k] = self._suppressed.get(k, 0) + 1
                return
            self._last_log[k] = now
            suppressed = self._suppressed.pop(k, 0)
        more = f" (+{suppressed} more since last report)" if suppressed else ""
        self._log.warning(
            "%s on %s: %s%s", what, k, reason if exc_info is None else repr(exc_info), more, exc_info=exc_info
        )

    def copy(self) -> dict[str, dict[str, int]]:
        with self._lock:
            return {k: dict(v) for k, v in self.by_key.items()}

    def totals(self) -> dict[str, int]:
        with self._lock:
            return {k: sum(v.values()) for k, v in self.by_key.items()}


class Inbox:
    """Decodes for a node: never raises, counts and rate-limits.

    One Inbox per node is enough; counters are per key (the concrete key expression
    the sample came on) and reason.  ``clock`` is a monotonic clock in seconds (for
    log rate-limiting and arrival times); inject a fake one in tests.  Thread-safe:
    Zenoh calls subscriber callbacks from its own threads.
    """

    OTHER_KEYS = _Counts.OTHER_KEYS

    def __init__(
        self,
        *,
        logger: logging.Logger | None = None,
        clock: Callable[[], float] = time.monotonic,
        log_interval_s: float = 1.0,
        max_keys: int = 64,
    ) -> None:
        lg = logger or log
        self._clock = clock
        self._max_keys = max_keys
        self._lock = threading.Lock()
        self._rejected = _Counts(lg, clock, log_interval_s, max_keys)
        self._errors = _Counts(lg, clock, log_interval_s, max_keys)
        self._accepted: dict[str, int] = {}
        self._last_ok: dict[str, float] = {}

    def decode(self, kind: Kind | str, key: str, payload: Any) -> Any | None:
        """Decode ``payload`` received on ``key``; None (counted, maybe logged) if rejected."""
        try:
            msg = decode(kind, payload)
        except WireError as e:
            self._rejected.add(key, e.reason, f"rejected payload ({e.detail:.200})" if e.detail else "rejected payload")
            return None
        except Exception as e:  # a codec bug must not kill a subscriber callback
            self._rejected.add(key, "internal", f"rejected payload ({e!r:.200})")
            return None
        now = self._clock()
        with self._lock:
            k = key if key in self._accepted or len(self._accepted) < self._max_keys else self.OTHER_KEYS
            self._accepted[k] = self._accepted.get(k, 0) + 1
            self._last_ok[k] = now
        return msg

    def sample(self, kind: Kind | str, sample: Any) -> Any | None:
        """:meth:`decode` a zenoh Sample (key taken from ``sample.key_expr``)."""
        return self.decode(kind, str(sample.key_expr), sample.payload)

    def guard(self, kind: Kind | str, key: str) -> Guard:
        """A callable bound to one kind and key (checks ``kind`` now, not at first message)."""
        _codec(kind)
        return Guard(self, Kind(kind), key)

    def callback(self, kind: Kind | str, on_message: Callable[[str, Any], None]) -> Callable[[Any], None]:
        """A zenoh subscriber callback: decodes each sample, calls ``on_message(key, msg)``
        for the accepted ones.  DELETE samples are ignored.  An exception from
        ``on_message`` is a bug in the receiver: counted per key (:meth:`error_counts`)
        and logged at most once a second, never raised into Zenoh's thread."""
        from zenoh import SampleKind  # here, so pure users of the codec never load zenoh

        _codec(kind)
        kind, delete = Kind(kind), SampleKind.DELETE

        def cb(sample: Any) -> None:
            if sample.kind == delete:
                return
            key = str(sample.key_expr)
            msg = self.decode(kind, key, sample.payload)
            if msg is not None:
                try:
                    on_message(key, msg)
                except Exception as e:  # noqa: BLE001 - counted and logged, the loop goes on
                    self.error(key, e)

        return cb

    def reject(self, kind: Kind | str, key: str, detail: str, reason: str = "value", n: int = 1) -> None:
        """Count ``n`` inputs the contract accepts but their receiver cannot use.

        For checks that need more than one field (a zero-length direction, say), and for
        inputs that are not wire payloads at all (an OSC message: ``kind`` "osc", ``key``
        where it came in, ``reason`` the source's): dropped and counted like any other
        rejection, and logged at most once a second per key.
        """
        self._rejected.add(key, reason, f"rejected input ({kind}: {detail:.200})", n=n)

    def error(self, key: str, exc: BaseException) -> None:
        """Count (and rate-limit the log of) a receiver that raised on an accepted payload."""
        self._errors.add(key, type(exc).__name__, "error handling a payload", exc_info=exc)

    def rejections(self) -> dict[str, dict[str, int]]:
        """Rejections so far: key -> reason -> count (a copy)."""
        return self._rejected.copy()

    def rejected_counts(self) -> dict[str, int]:
        """Rejections so far per key (what agent_state's ``rejected`` carries)."""
        return self._rejected.totals()

    def error_counts(self) -> dict[str, int]:
        """Receiver errors so far per key (what node_status's ``errors`` carries)."""
        return self._errors.totals()

    def accepted_counts(self) -> dict[str, int]:
        """Accepted payloads so far per key (a copy)."""
        with self._lock:
            return dict(self._accepted)

    def age(self, key: str) -> float | None:
        """Seconds since the last accepted payload on ``key`` arrived (arrival clock), or None."""
        last = self._last_ok.get(key)
        return None if last is None else self._clock() - last


class Guard:
    """:meth:`Inbox.decode` bound to one kind and key: ``guard(payload) -> message | None``."""

    __slots__ = ("inbox", "kind", "key")

    def __init__(self, inbox: Inbox, kind: Kind, key: str) -> None:
        self.inbox, self.kind, self.key = inbox, kind, key

    def __call__(self, payload: Any) -> Any | None:
        return self.inbox.decode(self.kind, self.key, payload)

    def age(self) -> float | None:
        """Seconds since the last accepted payload arrived, or None."""
        return self.inbox.age(self.key)


class Outbox:
    """Encodes one kind for one publisher and owns its ``seq`` (0, 1, 2, ...).

    ``put`` is where the bytes go, e.g. ``session.declare_publisher(key).put``; None to
    only encode.  ``clock`` is the wall clock for ``t`` (s).
    """

    def __init__(
        self,
        kind: Kind | str,
        put: Callable[[bytes], object] | None = None,
        *,
        start_seq: int = 0,
        clock: Callable[[], float] = time.time,
    ) -> None:
        _codec(kind)
        self.kind, self._put, self._clock = Kind(kind), put, clock
        self._seq = start_seq
        self._lock = threading.Lock()

    @property
    def next_seq(self) -> int:
        """The seq the next payload will carry."""
        return self._seq

    def encode(self, **fields: Any) -> bytes:
        """Encode with the next seq and ``t`` = now; the seq is spent only on success."""
        with self._lock:
            data = encode(self.kind, seq=self._seq, t=self._clock(), **fields)
            self._seq += 1
        return data

    def send(self, **fields: Any) -> bytes:
        """:meth:`encode` and hand the bytes to ``put``; returns them."""
        data = self.encode(**fields)
        if self._put is not None:
            self._put(data)
        return data
