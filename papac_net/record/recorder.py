"""Write a table's traffic into an MCAP file, one channel per concrete key.

:class:`Recorder` is the file side of ``papac record`` (no Zenoh here): it is fed
samples ``(key, payload, receive time)`` and liveliness changes, and writes

- every sample on a channel named by its key (message encoding ``msgpack``, the payload
  bytes exactly as received, the kind's JSON schema from :mod:`.schemas`), log time the
  receive time (ns, wall clock) and publish time the sender's ``t`` (ns) where the
  payload decodes;
- liveliness changes on :data:`LIVELINESS_TOPIC` (JSON);
- the table as ``foxglove.SceneUpdate`` on :data:`SCENE_TOPIC` and the motion bridge's
  mode changes as ``foxglove.Log`` on :data:`BRIDGE_LOG_TOPIC` (JSON), for Foxglove.

Chunks are small (:data:`CHUNK_BYTES`) and :meth:`Recorder.flush` (call it at least
once a second) ends the chunk in progress, so a recorder killed without warning leaves
a file readable up to its last complete chunk (:mod:`.reader`).  :class:`SeqTracker`
counts the gaps in each publisher's ``seq`` per key; :meth:`Recorder.close` writes the
summary as a metadata record and a JSON attachment.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

from mcap.writer import CompressionType, Writer

from papac_net.record import schemas
from papac_net.record.scene import log_message, scene_update
from papac_net.task.layout import Layout
from papac_net.wire import contract as c
from papac_net.wire.codec import WireError, decode

PROFILE = "papac"
CHUNK_BYTES = 64 * 1024
LIVELINESS_TOPIC = "/papac/liveliness"
SCENE_TOPIC = "/papac/scene"
BRIDGE_LOG_TOPIC = "/papac/bridge_log"
SUMMARY_NAME = "papac.summary"


@dataclass
class KeyStats:
    """What arrived on one key: messages, payloads that do not decode (every payload
    of a key outside the contract counts here too), gaps in ``seq``
    (messages lost between two that arrived), and publisher restarts (``seq`` going
    back: a new publisher session, not a loss)."""

    messages: int = 0
    invalid: int = 0
    gaps: int = 0
    lost: int = 0
    restarts: int = 0
    last_seq: int = field(default=-1, repr=False)


class SeqTracker:
    """Gap accounting per key: ``seq`` is +1 per message from 0 at publisher start."""

    def __init__(self) -> None:
        self.keys: dict[str, KeyStats] = {}

    def see(self, key: str, seq: int | None) -> None:
        """Count one message on ``key`` (``seq`` None: the payload did not decode)."""
        st = self.keys.get(key)
        if st is None:
            st = self.keys[key] = KeyStats()
        st.messages += 1
        if seq is None:
            st.invalid += 1
            return
        if st.last_seq >= 0:
            if seq > st.last_seq + 1:
                st.gaps += 1
                st.lost += seq - st.last_seq - 1
            elif seq <= st.last_seq:
                st.restarts += 1
        st.last_seq = seq

    def summary(self) -> dict[str, Any]:
        """Totals and per-key figures, JSON-able."""
        per = {
            k: {"messages": s.messages, "invalid": s.invalid, "gaps": s.gaps, "lost": s.lost, "restarts": s.restarts}
            for k, s in sorted(self.keys.items())
        }
        return {
            "messages": sum(s.messages for s in self.keys.values()),
            "invalid": sum(s.invalid for s in self.keys.values()),
            "gaps": sum(s.gaps for s in self.keys.values()),
            "lost": sum(s.lost for s in self.keys.values()),
            "keys": per,
        }


def _ns(t_s: float) -> int:
    return int(round(t_s * 1e9))


class Recorder:
    """An open MCAP recording; not thread-safe (feed it from one thread)."""

    def __init__(self, out: Path | str | BinaryIO, layout: Layout, table: str) -> None:
        self.table = c.validate_id(table, "table")
        self.layout = layout
        self._own = not hasattr(out, "write")
        self._fh: BinaryIO = Path(out).open("wb") if self._own else out  # type: ignore[arg-type,assignment]
        self.writer = Writer(self._fh, chunk_size=CHUNK_BYTES, compression=CompressionType.LZ4)
        self.writer.start(profile=PROFILE, library="papac-net")
        self.seqs = SeqTracker()
        self.started_ns = time.time_ns()
        self._schema: dict[c.Kind, int] = {}
        self._channels: dict[str, tuple[int, c.Kind | None]] = {}
        self._live = self._json_channel(LIVELINESS_TOPIC, schemas.LIVELINESS)
        self._scene = self._json_channel(SCENE_TOPIC, schemas.FOXGLOVE_SCENE_UPDATE)
        self._blog = self._json_channel(BRIDGE_LOG_TOPIC, schemas.FOXGLOVE_LOG)
        # The latest state the scene is drawn from (table frame, m).
        self._target: int | None = None
        self._disc: tuple[float, ...] | None = None
        self._holder: str | None = None
        self._agent_hands: dict[str, tuple[float, ...]] = {}
        self._coactor_hands: dict[str, tuple[float, ...]] = {}
        self._scene_dirty = True
        self._modes: dict[str, str] = {}
        self.closed = False

    def _json_channel(self, topic: str, schema: dict[str, Any]) -> int:
        sid = self.writer.register_schema(schema["title"], "jsonschema", schemas.encoded(schema))
        return self.writer.register_channel(topic, "json", sid)

    def _channel(self, key: str) -> tuple[int, c.Kind | None]:
        ch = self._channels.get(key)
        if ch is not None:
            return ch
        parsed = c.parse_key(key)
        kind = parsed[0] if parsed is not None and c.REGISTRY[parsed[0]].has_payload else None
        sid = 0  # no schema: a key outside the contract
        if kind is not None:
            sid = self._schema.get(kind, 0)
            if not sid:
                sid = self._schema[kind] = self.writer.register_schema(
                    schemas.schema_name(kind), "jsonschema", schemas.encoded(schemas.payload_schema(kind))
                )
        cid = self.writer.register_channel(key, "msgpack", sid, {"kind": kind.value if kind else ""})
        self._channels[key] = ch = (cid, kind)
        return ch

    # ------------------------------------------------------------------ input
    def sample(self, key: str, payload: bytes, recv_ns: int) -> None:
        """Record one sample: ``payload`` as received, ``recv_ns`` wall clock (ns)."""
        cid, kind = self._channel(key)
        msg = None
        if kind is not None:
            try:
                msg = decode(kind, payload)
            except WireError:
                msg = None
        self.seqs.see(key, None if msg is None else msg.seq)
        pub_ns = recv_ns if msg is None else _ns(msg.t)
        self.writer.add_message(cid, recv_ns, payload, pub_ns, sequence=(msg.seq if msg is not None else 0) % 2**32)
        if msg is not None:
            self._follow(kind, key, msg, recv_ns)

    def liveliness(self, key: str, alive: bool, recv_ns: int) -> None:
        """Record a liveliness token appearing (``alive``) or vanishing."""
        data = json.dumps({"key": key, "alive": alive}).encode()
        self.writer.add_message(self._live, recv_ns, data, recv_ns)

    def _follow(self, kind: c.Kind, key: str, msg: Any, recv_ns: int) -> None:
        if kind is c.Kind.TASK_STATE:
            self._target = None if msg.target is None else msg.target.index
            self._disc = None if msg.disc is None else msg.disc.p
            self._holder = None if msg.disc is None else msg.disc.holder
            self._scene_dirty = True
        elif kind is c.Kind.TRACKER_HAND:
            self._coactor_hands[key.split("/")[3]] = msg.p
            self._scene_dirty = True
        elif kind is c.Kind.HAND_ACTUAL:
            self._agent_hands[key.split("/")[3]] = msg.p
            self._scene_dirty = True
        elif kind is c.Kind.BRIDGE_STATE:
            bridge = key.split("/")[3]
            if self._modes.get(bridge) != msg.mode:
                old = self._modes.get(bridge)
                self._modes[bridge] = msg.mode
                text = f"bridge {bridge}: {old or 'start'} -> {msg.mode}"
                level = 2 if msg.mode in ("tracking", "slowed") else 3
                data = json.dumps(log_message(recv_ns, f"bridge/{bridge}", text, level)).encode()
                self.writer.add_message(self._blog, recv_ns, data, recv_ns)

    def scene(self, now_ns: int) -> bool:
        """Write a SceneUpdate if anything it shows changed since the last (call ~30 Hz)."""
        if not self._scene_dirty:
            return False
        self._scene_dirty = False
        upd = scene_update(
            self.layout,
            now_ns,
            target=self._target,
            disc=self._disc,
            holder=self._holder,
            agent_hands=self._agent_hands,
            coactor_hands=self._coactor_hands,
        )
        self.writer.add_message(self._scene, now_ns, json.dumps(upd, separators=(",", ":")).encode(), now_ns)
        return True

    # ----------------------------------------------------------------- output
    def flush(self) -> None:
        """End the chunk in progress and hand everything to the OS (a kill -9 after
        this loses nothing before it)."""
        self.writer.flush()
        try:
            os.fsync(self._fh.fileno())
        except (OSError, AttributeError, ValueError):  # a pipe or an in-memory buffer
            pass

    def summary(self) -> dict[str, Any]:
        """The loss accounting so far (see :class:`SeqTracker`), with the table and times."""
        return {
            "table": self.table,
            "started_ns": self.started_ns,
            "duration_s": round((time.time_ns() - self.started_ns) / 1e9, 3),
            "channels": len(self._channels),
            **self.seqs.summary(),
        }

    def close(self) -> dict[str, Any]:
        """Write the summary (metadata record and ``summary.json`` attachment), the
        MCAP summary section and close; returns the summary."""
        if self.closed:
            return self.summary()
        summ = self.summary()
        now = time.time_ns()
        flat = {k: json.dumps(v) if not isinstance(v, str) else v for k, v in summ.items()}
        self.writer.add_metadata(SUMMARY_NAME, flat)
        self.writer.add_attachment(now, now, "summary.json", "application/json", json.dumps(summ).encode())
        self.writer.finish()
        if self._own:
            self._fh.close()
        self.closed = True
        return summ
