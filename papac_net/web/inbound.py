"""What the page may send, checked like wire input (pure: no I/O).

Every message from a browser is a JSON object with a ``type``.  The only ones acted on:

- ``{"type": "hand", "id": n, "p": [x, y, z], "vel": [vx, vy, vz]}`` (player only): one
  hand sample in the table frame, m and m/s; ``id`` is the page's own counter, echoed in
  the ``sp`` reply that carries the agent's answer (the latency benchmark).
- ``{"type": "away"}`` / ``{"type": "back"}`` (player only): the page lost or regained
  focus or visibility; the node drops or re-declares the player's liveliness token.
- ``{"type": "echo", "id": n}``: sent straight back (the WebSocket latency floor).

Anything else (not JSON, NaN or Infinity literals, oversize, a hand off the table, an
absurd speed, too many messages per second) raises :class:`PageInputError` with a reason
code; the caller counts it and drops it.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any

#: Largest message accepted from a page, bytes (a hand sample is about 120).
MAX_MESSAGE_BYTES = 1024

#: Every reason :class:`PageInputError` may carry.
REASONS = ("oversize", "not_json", "not_object", "type", "value", "off_table", "speed", "rate", "role")


class PageInputError(ValueError):
    """A page message that is refused; ``reason`` is one of :data:`REASONS`."""

    def __init__(self, reason: str, detail: str = "") -> None:
        super().__init__(f"{reason}: {detail}" if detail else reason)
        self.reason = reason


@dataclass(frozen=True)
class HandBounds:
    """Where a hand sample may be, table frame (m), and how fast it may move (m/s).

    Generous round the table (a hand reaching past the edge is real), but a hand metres
    away or moving faster than any arm can is a broken page or a hostile one.
    """

    x_lo: float
    x_hi: float
    y_lo: float
    y_hi: float
    z_lo: float
    z_hi: float
    speed_max: float = 10.0

    @classmethod
    def for_table(cls, length: float, width: float, margin: float = 0.3, z_max: float = 0.6) -> HandBounds:
        """Bounds for a ``length`` x ``width`` table (m) with ``margin`` all round."""
        return cls(-length / 2 - margin, length / 2 + margin, -margin, width + margin, -0.02, z_max)


@dataclass(frozen=True)
class HandSample:
    """A checked hand sample: position (m), velocity (m/s), the page's sample id."""

    id: int
    p: tuple[float, float, float]
    vel: tuple[float, float, float]


def _no_constants(name: str) -> Any:
    raise PageInputError("value", f"{name} is not a number JSON allows")


def parse(data: str | bytes) -> dict[str, Any]:
    """The JSON object in ``data``; raises :class:`PageInputError` for anything else."""
    if len(data) > MAX_MESSAGE_BYTES:
        raise PageInputError("oversize", f"{len(data)} bytes > {MAX_MESSAGE_BYTES}")
    try:
        msg = json.loads(data, parse_constant=_no_constants)
    except PageInputError:
        raise
    except (ValueError, UnicodeDecodeError, RecursionError) as e:
        raise PageInputError("not_json", str(e)[:80]) from None
    if not isinstance(msg, dict):
        raise PageInputError("not_object", type(msg).__name__)
    if not isinstance(msg.get("type"), str):
        raise PageInputError("type", "no string 'type'")
    return msg


def _vec3(msg: dict[str, Any], name: str) -> tuple[float, float, float]:
    v = msg.get(name)
    if not isinstance(v, list) or len(v) != 3:
        raise PageInputError("value", f"{name} must be a list of 3 numbers")
    out = []
    for x in v:
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
            raise PageInputError("value", f"{name} has a non-number or non-finite entry")
        out.append(float(x))
    return out[0], out[1], out[2]


def hand_sample(msg: dict[str, Any], bounds: HandBounds) -> HandSample:
    """Check a ``hand`` message against ``bounds``; raises :class:`PageInputError`."""
    sid = msg.get("id", -1)
    if isinstance(sid, bool) or not isinstance(sid, int) or not -1 <= sid < 2**53:
        raise PageInputError("value", "id must be an integer")
    p, vel = _vec3(msg, "p"), _vec3(msg, "vel")
    b = bounds
    if not (b.x_lo <= p[0] <= b.x_hi and b.y_lo <= p[1] <= b.y_hi and b.z_lo <= p[2] <= b.z_hi):
        raise PageInputError("off_table", f"p = [{p[0]:.3g}, {p[1]:.3g}, {p[2]:.3g}] m")
    if math.hypot(*vel) > b.speed_max:
        raise PageInputError("speed", f"|vel| = {math.hypot(*vel):.3g} m/s > {b.speed_max:g}")
    return HandSample(sid, p, vel)


class RateLimit:
    """A token bucket: ``rate`` messages per second sustained, ``burst`` at once.

    A page sends about 60-120 samples a second; a flood beyond the bucket is refused,
    message by message, so the wire never carries more than the bucket lets through.
    """

    def __init__(self, rate: float = 250.0, burst: float = 50.0) -> None:
        self.rate, self.burst = rate, burst
        self._tokens, self._last = burst, None

    def allow(self, now: float) -> bool:
        """Whether one more message at monotonic time ``now`` (s) fits."""
        if self._last is not None:
            self._tokens = min(self.burst, self._tokens + (now - self._last) * self.rate)
        self._last = now
        if self._tokens >= 1.0:
            self._tokens -= 1.0
            return True
        return False
