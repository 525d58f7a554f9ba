"""Read a recording: every message in file order, a file cut short included.

A recorder killed without warning leaves no summary section and maybe half a chunk;
:func:`read` streams the file record by record (``mcap``'s non-seeking reader) and
stops at the first record that is cut short, saying so in :attr:`Recording.truncated`.
"""

from __future__ import annotations

import json
import struct
from collections.abc import Collection, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader, make_reader
from mcap.records import Channel, Message

from papac_net.record.recorder import SUMMARY_NAME
from papac_net.wire.codec import WireError, decode
from papac_net.wire.contract import Kind, parse_key


@dataclass
class Recording:
    """What :func:`read` found: ``messages`` in file order as ``(channel, message)``."""

    messages: list[tuple[Channel, Message]] = field(default_factory=list)
    truncated: bool = False
    error: str = ""

    def by_topic(self) -> dict[str, list[Message]]:
        """Messages per channel topic, in file order."""
        out: dict[str, list[Message]] = {}
        for ch, m in self.messages:
            out.setdefault(ch.topic, []).append(m)
        return out

    def decoded(self, kinds: Collection[Kind]) -> Iterator[tuple[int, Kind, dict[str, str], Any]]:
        """``(log time ns, kind, key parameters, message)`` of each message of ``kinds``, in
        file order, decoded by the wire contract; other keys and payloads that do not decode
        are skipped."""
        for ch, m in self.messages:
            parsed = parse_key(ch.topic)
            if parsed is None or parsed[0] not in kinds:
                continue
            try:
                msg = decode(parsed[0], m.data)
            except WireError:
                continue
            yield m.log_time, parsed[0], parsed[1], msg


def iter_messages(path: Path | str) -> Iterator[tuple[Channel, Message]]:
    """Every message of ``path`` in file order; raises at a truncated tail (see :func:`read`)."""
    with Path(path).open("rb") as fh:
        for _schema, channel, message in NonSeekingReader(fh).iter_messages(log_time_order=False):
            yield channel, message


def read(path: Path | str) -> Recording:
    """Every message of ``path`` up to its last complete chunk."""
    rec = Recording()
    try:
        for item in iter_messages(path):
            rec.messages.append(item)
    except (McapError, struct.error, EOFError) as e:  # a record cut short by the kill
        rec.truncated, rec.error = True, f"{type(e).__name__}: {e}"
    return rec


def summary(path: Path | str) -> dict[str, Any] | None:
    """The recorder's summary (loss accounting), or None if it never closed cleanly."""
    with Path(path).open("rb") as fh:
        try:
            for meta in make_reader(fh).iter_metadata():
                if meta.name == SUMMARY_NAME:
                    return {k: v if k == "table" else json.loads(v) for k, v in meta.metadata.items()}
        except McapError:
            return None
    return None
