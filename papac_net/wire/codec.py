"""Encode and strictly decode the payloads of :mod:`papac_net.wire.contract`.

- :func:`encode` builds a msgpack payload, filling ``v`` (and ``t`` if omitted), and
  validates it with the same rules the receiver applies, so nothing we send is
  something we would reject.  It is lenient about *Python* types (tuples, numpy arrays
  and scalars are converted) but strict about *names*: an unknown field is an error,
  because at the sender it is a typo.
- :func:`decode` is strict about everything except unknown fields, which it drops:
  within one schema version a newer sender may add optional fields, and older
  receivers must keep working (see docs/keys.md, "Versioning").  Every failure is a
  :class:`WireError` with a ``reason`` code; nothing else escapes.
- :class:`Inbox` wraps decode for nodes: it never raises, counts rejections per key and
  reason, logs at most once per second per key and remembers arrival times (the
  staleness clock).
- :class:`Outbox` owns a publisher's ``seq`` counter.

Decoding runs at up to 1 kHz per key in Python, so the validators are closures
compiled once per kind from the contract, with a fast path for the common case.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Mapping
from numbers import Integral, Real
from typing import Any, Callable

import msgpack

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
REASONS = ("oversize", "not_msgpack", "not_map", "version", "missing", "type", "shape",
           "non_finite", "magnitude", "value", "unknown_field", "internal")


class WireError(ValueError):
    """A payload that breaks the contract.  ``reason`` is one of :data:`REASONS`."""

    def __init__(self, reason: str, detail: str = "", kind: str | None = None) -> None:
        super().__init__(reason, detail)
        self.reason, self.detail, self.kind = reason, detail, kind

    def __str__(self) -> str:
        head = f"{self.kind or '?'}: {self.reason}"
        return f"{head}: {self.detail}" if self.detail else head


_MISSING = object()


def _num_error(x: Any, lo: float, hi: float, path: str) -> WireError:
    if isinstance(x, float) and not math.isfinite(x):
        return WireError("non_finite", f"{path} = {x!r}")
    return WireError("magnitude", f"{path} = {x!r} outside [{lo:g}, {hi:g}]")


def _type_error(path: str, want: str, x: Any) -> WireError:
    return WireError("type", f"{path}: expected {want}, got {type(x).__name__}")


def _is_boolish(x: Any) -> bool:
    # numpy's bool is neither a bool nor an Integral subclass, but is a bool all the same.
    return type(x).__name__ in ("bool", "bool_")


# ---------------------------------------------------------------------------
# Decode-side checkers: accept exactly the msgpack-native types, return normalised values.


def _checker(ft: FieldType, path: str) -> Callable[[Any], Any]:
    if isinstance(ft, Float):
        lo, hi = ft.lo, ft.hi

        def check_float(x: Any) -> float:
            tx = type(x)
            if tx is float:
                if lo <= x <= hi:  # False for NaN too, sorted out in _num_error
                    return x
            elif tx is int:
                if lo <= x <= hi:
                    return float(x)
            else:
                raise _type_error(path, "a number", x)
            raise _num_error(x, lo, hi, path)
        return check_float

    if isinstance(ft, Int):
        ilo, ihi = ft.lo, ft.hi

        def check_int(x: Any) -> int:
            if type(x) is not int:  # excludes bool
                raise _type_error(path, "an int", x)
            if ilo <= x <= ihi:
                return x
            raise WireError("magnitude", f"{path} = {x} outside [{ilo}, {ihi}]")
        return check_int

    if isinstance(ft, Bool):
        def check_bool(x: Any) -> bool:
            if type(x) is not bool:
                raise _type_error(path, "a bool", x)
            return x
        return check_bool

    if isinstance(ft, Choice):
        options = frozenset(ft.options)

        def check_choice(x: Any) -> str:
            if type(x) is not str:
                raise _type_error(path, "a str", x)
            if x not in options:
                raise WireError("value", f"{path} = {x[:64]!r} not one of {sorted(options)}")
            return x
        return check_choice

    if isinstance(ft, Ident):
        match = ID_RE.match

        def check_ident(x: Any) -> str:
            if type(x) is not str:
                raise _type_error(path, "an identifier str", x)
            if match(x) is None:
                raise WireError("value", f"{path} = {x[:80]!r} is not an identifier")
            return x
        return check_ident

    if isinstance(ft, Text):
        max_len = ft.max_len

        def check_text(x: Any) -> str:
            if type(x) is not str:
                raise _type_error(path, "a str", x)
            if len(x) > max_len:
                raise WireError("shape", f"{path}: {len(x)} chars > {max_len}")
            return x
        return check_text

    if isinstance(ft, Vec):
        n, lim = ft.n, ft.limit
        nlim = -lim

        def check_vec(x: Any) -> list[float]:
            if type(x) is not list:
                raise _type_error(path, f"a list of {n} numbers", x)
            if len(x) != n:
                raise WireError("shape", f"{path}: {len(x)} elements, expected {n}")
            convert = False
            for e in x:
                te = type(e)
                if te is float:
                    if nlim <= e <= lim:
                        continue
                elif te is int:
                    convert = True
                    if nlim <= e <= lim:
                        continue
                raise _vec_error(x, lim, path)
            return [float(e) for e in x] if convert else x
        return check_vec

    if isinstance(ft, Struct):
        return _struct_checker(ft.fields, path + ".")

    if isinstance(ft, MapOf):
        key_check = _checker(ft.key, f"{path} key")
        val_check = _checker(ft.value, f"{path} value")
        max_items = ft.max_items

        def check_map(x: Any) -> dict[str, Any]:
            if type(x) is not dict:
                raise _type_error(path, "a map", x)
            if len(x) > max_items:
                raise WireError("shape", f"{path}: {len(x)} entries > {max_items}")
            return {key_check(k): val_check(v) for k, v in x.items()}
        return check_map

    if isinstance(ft, Open):
        depth = ft.max_depth
        return lambda x: _check_open(x, depth, path)

    raise TypeError(f"no checker for {ft!r}")


def _vec_error(x: list[Any], lim: float, path: str) -> WireError:
    # Slow path, only on failure: find the first bad element and say why.
    for i, e in enumerate(x):
        if type(e) is not float and type(e) is not int:
            return _type_error(f"{path}[{i}]", "a number", e)
        if not -lim <= e <= lim:
            return _num_error(e, -lim, lim, f"{path}[{i}]")
    return WireError("internal", path)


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
                raise _type_error(f"{path} key", "a str", k)
            out[k] = _check_open(v, depth - 1, f"{path}.{k}" if path else k)
        return out
    raise _type_error(path, "nil/bool/int/float/str/list/map", x)


def _struct_checker(fields: tuple[Field, ...], prefix: str) -> Callable[[Any], dict[str, Any]]:
    specs = [(f.name, _checker(f.type, prefix + f.name), f.required and not f.nullable, f.nullable)
             for f in fields]
    where = prefix.rstrip(".") or "payload"

    def check_struct(d: Any) -> dict[str, Any]:
        if type(d) is not dict:
            raise _type_error(where, "a map", d)
        out = {}
        get = d.get
        for name, check, must_have_value, nullable in specs:
            val = get(name, _MISSING)
            if val is None:
                if must_have_value:
                    raise WireError("type", f"{prefix}{name}: nil not allowed")
                out[name] = None
            elif val is _MISSING:
                if must_have_value or nullable:
                    raise WireError("missing", f"{prefix}{name}")
                out[name] = None
            else:
                out[name] = check(val)
        return out
    return check_struct


# ---------------------------------------------------------------------------
# Encode-side coercers: turn Python/numpy values into msgpack-native ones, then check.


def _coercer(ft: FieldType, path: str) -> Callable[[Any], Any]:
    check = _checker(ft, path)
    if isinstance(ft, Float):
        def coerce_float(x: Any) -> float:
            if _is_boolish(x) or not isinstance(x, Real):
                raise _type_error(path, "a number", x)
            try:
                return check(float(x))
            except OverflowError:
                raise WireError("magnitude", f"{path} = {x!r}") from None
        return coerce_float
    if isinstance(ft, Int):
        def coerce_int(x: Any) -> int:
            if _is_boolish(x) or not isinstance(x, Integral):
                raise _type_error(path, "an int", x)
            return check(int(x))
        return coerce_int
    if isinstance(ft, Bool):
        def coerce_bool(x: Any) -> bool:
            if not _is_boolish(x):
                raise _type_error(path, "a bool", x)
            return check(bool(x))
        return coerce_bool
    if isinstance(ft, (Choice, Ident, Text)):
        def coerce_str(x: Any) -> str:
            if not isinstance(x, str):
                raise _type_error(path, "a str", x)
            return check(str(x))  # str() turns a StrEnum member into a plain str
        return coerce_str
    if isinstance(ft, Vec):
        elem = _coercer(Float(-ft.limit, ft.limit), path)

        def coerce_vec(x: Any) -> list[float]:
            if hasattr(x, "tolist"):
                x = x.tolist()
            if not isinstance(x, (list, tuple)):
                raise _type_error(path, f"a sequence of {ft.n} numbers", x)
            if len(x) != ft.n:
                raise WireError("shape", f"{path}: {len(x)} elements, expected {ft.n}")
            return [elem(e) for e in x]
        return coerce_vec
    if isinstance(ft, Struct):
        return _struct_coercer(ft.fields, path + ".", open_rest=False)
    if isinstance(ft, MapOf):
        kc, vc = _coercer(ft.key, f"{path} key"), _coercer(ft.value, f"{path} value")

        def coerce_map(x: Any) -> dict[str, Any]:
            if not isinstance(x, Mapping):
                raise _type_error(path, "a mapping", x)
            if len(x) > ft.max_items:
                raise WireError("shape", f"{path}: {len(x)} entries > {ft.max_items}")
            return {kc(k): vc(v) for k, v in x.items()}
        return coerce_map
    if isinstance(ft, Open):
        return lambda x: check(_to_native(x))
    raise TypeError(f"no coercer for {ft!r}")


def _to_native(x: Any) -> Any:
    if hasattr(x, "tolist"):  # numpy arrays and scalars
        x = x.tolist()
    if isinstance(x, Mapping):
        return {k: _to_native(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_to_native(e) for e in x]
    return x


def _struct_coercer(fields: tuple[Field, ...], prefix: str, open_rest: bool) -> Callable[[Any], dict[str, Any]]:
    specs = [(f.name, _coercer(f.type, prefix + f.name), f) for f in fields]
    known = {f.name for f in fields}
    open_check = _coercer(Open(), prefix.rstrip("."))

    def coerce_struct(d: Any) -> dict[str, Any]:
        if not isinstance(d, Mapping):
            raise _type_error(prefix.rstrip(".") or "payload", "a mapping", d)
        out = {}
        for name, coerce, f in specs:
            val = d.get(name)
            if val is None:
                if f.nullable:
                    out[name] = None
                elif f.required:
                    raise WireError("missing", f"{prefix}{name}")
            else:
                out[name] = coerce(val)
        extra = [k for k in d if k not in known]
        if extra:
            if not open_rest:
                raise WireError("unknown_field", f"{prefix}{', '.join(map(str, extra))}")
            out.update(open_check({k: d[k] for k in extra}))
        return out
    return coerce_struct


# ---------------------------------------------------------------------------
# Per-kind codecs.


class _KindCodec:
    __slots__ = ("kind", "max_bytes", "check", "coerce")

    def __init__(self, kind: Kind) -> None:
        spec = REGISTRY[kind]
        self.kind, self.max_bytes = kind, spec.max_bytes
        fields = HEADER[1:] + spec.fields  # v is checked on its own, first
        struct_check = _struct_checker(fields, "")
        if spec.open_fields:
            known = {f.name for f in fields}

            def check(d: dict[str, Any]) -> dict[str, Any]:
                out = struct_check(d)
                for k, val in d.items():
                    if k not in known and k != "v":
                        if type(k) is not str:
                            raise _type_error("payload key", "a str", k)
                        out[k] = _check_open(val, Open().max_depth, k)
                return out
            self.check = check
        else:
            self.check = struct_check
        self.coerce = _struct_coercer(fields, "", open_rest=spec.open_fields)


_CODECS: dict[str, _KindCodec] = {k: _KindCodec(k) for k, s in REGISTRY.items() if s.has_payload}
_unpackb, _packb = msgpack.unpackb, msgpack.packb


def _codec(kind: str) -> _KindCodec:
    try:
        return _CODECS[kind]
    except KeyError:
        raise ValueError(f"no payload kind {kind!r}; kinds: {', '.join(_CODECS)}") from None


def encode(kind: Kind | str, /, **fields: Any) -> bytes:
    """Encode one ``kind`` payload (msgpack bytes).

    ``seq`` is required; ``t`` defaults to ``time.time()`` (s); ``v`` is filled in.
    Vectors may be lists, tuples or numpy arrays.  Raises :class:`WireError` (with
    ``reason``) if the result would be rejected by :func:`decode`, or names an unknown
    field.
    """
    codec = _codec(kind)
    v = fields.pop("v", SCHEMA_VERSION)
    if v != SCHEMA_VERSION or _is_boolish(v):
        raise WireError("version", f"v = {v!r}, this code speaks {SCHEMA_VERSION}", kind)
    if fields.get("t") is None:
        fields["t"] = time.time()
    try:
        body = codec.coerce(fields)
    except WireError as e:
        e.kind = codec.kind
        raise
    data = _packb({"v": SCHEMA_VERSION, **body}, use_bin_type=True)
    if len(data) > codec.max_bytes:
        raise WireError("oversize", f"{len(data)} bytes > {codec.max_bytes}", str(kind))
    return data


def _as_bytes(payload: Any) -> bytes:
    if isinstance(payload, (bytes, bytearray, memoryview)):
        return payload  # type: ignore[return-value]
    to_bytes = getattr(payload, "to_bytes", None)  # zenoh.ZBytes
    if to_bytes is not None:
        return to_bytes()
    raise WireError("not_msgpack", f"payload is a {type(payload).__name__}, not bytes")


def decode(kind: Kind | str, payload: bytes) -> dict[str, Any]:
    """Strictly decode one ``kind`` payload (bytes, or a zenoh ZBytes).

    Returns a new dict with ``v``, ``t``, ``seq`` and every field of the kind (absent
    optional fields are None; vector elements are floats; unknown fields are dropped,
    except on open-ended kinds).  Raises :class:`WireError` and nothing else.
    """
    codec = _codec(kind)
    if type(payload) is not bytes:
        payload = _as_bytes(payload)
    if len(payload) > codec.max_bytes:
        raise WireError("oversize", f"{len(payload)} bytes > {codec.max_bytes}", codec.kind)
    try:
        obj = _unpackb(payload, raw=False, strict_map_key=False)
    except Exception as e:  # msgpack raises a zoo (ValueError, ExtraData, TypeError, ...)
        raise WireError("not_msgpack", type(e).__name__, codec.kind) from None
    if type(obj) is not dict:
        raise WireError("not_map", f"top level is a {type(obj).__name__}", codec.kind)
    v = obj.get("v")
    if v != SCHEMA_VERSION or type(v) is not int:
        raise WireError("version", f"v = {v!r:.40}, this code speaks {SCHEMA_VERSION}", codec.kind)
    try:
        out = codec.check(obj)
    except WireError as e:
        e.kind = codec.kind
        raise
    except RecursionError:
        raise WireError("shape", "nested too deep", codec.kind) from None
    out["v"] = SCHEMA_VERSION
    return out


# ---------------------------------------------------------------------------
# Node helpers.


class Inbox:
    """Decodes for a node: never raises, counts and rate-limits.

    One Inbox per node is enough; counters are per key (the concrete key expression
    the sample came on) and reason.  ``clock`` is a monotonic clock in seconds (for
    log rate-limiting and arrival times); inject a fake one in tests.  Thread-safe:
    Zenoh calls subscriber callbacks from its own threads.
    """

    OTHER_KEYS = "<other keys>"

    def __init__(self, *, logger: logging.Logger | None = None, clock: Callable[[], float] = time.monotonic,
                 log_interval_s: float = 1.0, max_keys: int = 64) -> None:
        self._log = logger or log
        self._clock = clock
        self._interval = log_interval_s
        # Bounded because a wildcard subscription lets any peer invent new keys.
        self._max_keys = max_keys
        self._lock = threading.Lock()
        self._rejections: dict[str, dict[str, int]] = {}
        self._accepted: dict[str, int] = {}
        self._last_ok: dict[str, float] = {}
        self._last_log: dict[str, float] = {}
        self._suppressed: dict[str, int] = {}

    def _bucket(self, key: str, table: dict[str, Any]) -> str:
        if key in table or len(table) < self._max_keys:
            return key
        return self.OTHER_KEYS

    def decode(self, kind: Kind | str, key: str, payload: Any) -> dict[str, Any] | None:
        """Decode ``payload`` received on ``key``; None (counted, maybe logged) if rejected."""
        try:
            msg = decode(kind, payload)
        except WireError as e:
            self._reject(key, e)
            return None
        except Exception as e:  # a codec bug must not kill a subscriber callback
            self._reject(key, WireError("internal", repr(e), str(kind)))
            return None
        now = self._clock()
        with self._lock:
            k = self._bucket(key, self._accepted)
            self._accepted[k] = self._accepted.get(k, 0) + 1
            self._last_ok[k] = now
        return msg

    def sample(self, kind: Kind | str, sample: Any) -> dict[str, Any] | None:
        """:meth:`decode` a zenoh Sample (key taken from ``sample.key_expr``)."""
        return self.decode(kind, str(sample.key_expr), sample.payload)

    def guard(self, kind: Kind | str, key: str) -> "Guard":
        """A callable bound to one kind and key (checks ``kind`` now, not at first message)."""
        _codec(kind)
        return Guard(self, Kind(kind), key)

    def callback(self, kind: Kind | str, on_message: Callable[[str, dict[str, Any]], None]) -> Callable[[Any], None]:
        """A zenoh subscriber callback: decodes each sample, calls ``on_message(key, msg)``
        for the accepted ones.  Liveliness-style DELETE samples are ignored."""
        _codec(kind)
        kind = Kind(kind)

        def cb(sample: Any) -> None:
            if str(sample.kind).endswith("DELETE"):  # no zenoh import in the codec
                return
            key = str(sample.key_expr)
            msg = self.decode(kind, key, sample.payload)
            if msg is not None:
                on_message(key, msg)
        return cb

    def reject(self, kind: Kind | str, key: str, detail: str) -> None:
        """Count a payload the contract accepts but its receiver cannot use (reason "value").

        For checks that need more than one field (a zero-length direction, say): the
        payload is dropped and counted like any other rejection.
        """
        self._reject(key, WireError("value", detail, str(kind)))

    def _reject(self, key: str, err: WireError) -> None:
        now = self._clock()
        with self._lock:
            k = self._bucket(key, self._rejections)
            reasons = self._rejections.setdefault(k, {})
            reasons[err.reason] = reasons.get(err.reason, 0) + 1
            last = self._last_log.get(k)
            if last is not None and now - last < self._interval:
                self._suppressed[k] = self._suppressed.get(k, 0) + 1
                return
            self._last_log[k] = now
            suppressed = self._suppressed.pop(k, 0)
        self._log.warning("rejected payload on %s: %s%s", k, err,
                          f" (+{suppressed} more since last report)" if suppressed else "")

    def rejections(self) -> dict[str, dict[str, int]]:
        """Rejections so far: key -> reason -> count (a copy)."""
        with self._lock:
            return {k: dict(v) for k, v in self._rejections.items()}

    def rejected_counts(self) -> dict[str, int]:
        """Rejections so far per key (what agent_state's ``rejected`` carries)."""
        with self._lock:
            return {k: sum(v.values()) for k, v in self._rejections.items()}

    def accepted_counts(self) -> dict[str, int]:
        """Accepted payloads so far per key (a copy)."""
        with self._lock:
            return dict(self._accepted)

    def age(self, key: str) -> float | None:
        """Seconds since the last accepted payload on ``key`` arrived (arrival clock), or None."""
        last = self._last_ok.get(key)
        return None if last is None else self._clock() - last


class Guard:
    """:meth:`Inbox.decode` bound to one kind and key: ``guard(payload) -> dict | None``."""

    __slots__ = ("inbox", "kind", "key")

    def __init__(self, inbox: Inbox, kind: Kind, key: str) -> None:
        self.inbox, self.kind, self.key = inbox, kind, key

    def __call__(self, payload: Any) -> dict[str, Any] | None:
        return self.inbox.decode(self.kind, self.key, payload)

    def age(self) -> float | None:
        """Seconds since the last accepted payload arrived, or None."""
        return self.inbox.age(self.key)


class Outbox:
    """Encodes one kind for one publisher and owns its ``seq`` (0, 1, 2, ...).

    ``put`` is where the bytes go, e.g. ``session.declare_publisher(key).put``; None to
    only encode.  ``clock`` is the wall clock for ``t`` (s).
    """

    def __init__(self, kind: Kind | str, put: Callable[[bytes], object] | None = None, *,
                 start_seq: int = 0, clock: Callable[[], float] = time.time) -> None:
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
