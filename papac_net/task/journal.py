"""The records file as the session's journal: a header, trial records, and markers.

JSON lines, one object each, appended and fsynced by the task node:

- ``{"record": "header", ...}`` first: who, what and how (session id, seed, layout,
  protocol, their hash, actors, trials, participant, condition, start time UTC);
- ``{"record": "start", "trial": k, "t_utc": ...}`` when trial ``k``'s disc appears, so
  a restarted task knows that trial was interrupted (it is run again, marked ``retry``);
- a trial record (no ``record`` key, :class:`~papac_net.task.record.TrialRecord`'s
  fields) when a trial ends, completed or abandoned;
- ``{"record": "end", "reason": "completed" | "aborted", ...}`` when the session ends.

A file whose header matches the session asked for is resumed at its first trial without
a record; one that does not is refused, naming what differs.  A last line cut short by a
crash is dropped (and kept aside in ``<records>.truncated-<stamp>``).
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import hashlib
import json
import os
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from papac_net.task.record import TrialRecord

#: Header entries that identify a session: a file that differs in any is another session.
IDENTITY = ("seed", "trials", "actors", "participant", "condition", "layout", "protocol")


class SessionMismatch(Exception):
    """The records file belongs to another session; ``differences`` names the entries."""

    def __init__(self, path: Path, differences: list[str]) -> None:
        self.path, self.differences = path, differences
        super().__init__(
            f"{path} holds another session (differs in {', '.join(differences)}); "
            "give another --records file, or --new-session to move it aside"
        )


def utc_now() -> str:
    """The wall clock now, ISO 8601 UTC with microseconds (``2026-12-14T22:16:29.123456+00:00``)."""
    return dt.datetime.now(dt.UTC).isoformat()


def stamp() -> str:
    """A file-name-safe UTC timestamp (``20261214T221629Z``)."""
    return dt.datetime.now(dt.UTC).strftime("%Y%m%dT%H%M%S%fZ")


def config_hash(layout: Any, protocol: Any) -> str:
    """SHA-256 of the layout and protocol, as canonical JSON (hex)."""
    blob = json.dumps({"layout": _plain(layout), "protocol": _plain(protocol)}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()


def _plain(obj: Any) -> Any:
    """Dataclasses and tuples as JSON's maps and lists (so a header read back compares equal)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        obj = dataclasses.asdict(obj)
    return json.loads(json.dumps(obj))


def make_header(
    *,
    seed: int,
    trials: int,
    actors: tuple[str, str],
    layout: Any,
    protocol: Any,
    table: str,
    participant: str | None = None,
    condition: str | None = None,
) -> dict[str, Any]:
    """A new session's header (a fresh session id, started now)."""
    return {
        "record": "header",
        "session": uuid.uuid4().hex,
        "seed": seed,
        "trials": trials,
        "actors": list(actors),
        "participant": participant,
        "condition": condition,
        "table": table,
        "layout": _plain(layout),
        "protocol": _plain(protocol),
        "params_sha256": config_hash(layout, protocol),
        "started_utc": utc_now(),
    }


def differences(old: dict[str, Any], new: dict[str, Any]) -> list[str]:
    """The identity entries in which two headers differ, dotted for layout and protocol
    (``seed``, ``protocol.blocks``, ``layout.target_radius``)."""
    out = []
    for key in IDENTITY:
        a, b = old.get(key), new.get(key)
        if a == b:
            continue
        if isinstance(a, dict) and isinstance(b, dict):
            out += [f"{key}.{k}" for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k)]
        else:
            out.append(key)
    return out


@dataclass
class Journal:
    """What a records file holds, read back."""

    header: dict[str, Any] | None = None
    trials: list[dict[str, Any]] = field(default_factory=list)  # trial records, in file order
    started: list[int] = field(default_factory=list)  # trials whose start was journalled
    end: dict[str, Any] | None = None
    truncated: str | None = None  # a last line cut short, dropped

    @property
    def recorded(self) -> set[int]:
        """Indices of the trials that have a record."""
        return {int(t["trial"]) for t in self.trials}

    def next_trial(self) -> int:
        """The first trial index without a record."""
        done, k = self.recorded, 0
        while k in done:
            k += 1
        return k

    def interrupted(self) -> int | None:
        """The trial that had started but has no record (it was running at the crash)."""
        k = self.next_trial()
        return k if k in self.started else None

    def completed(self) -> int:
        return sum(1 for t in self.trials if t.get("completed"))


def parse(text: str) -> Journal:
    """Read a records file's text.  A last line that is not complete JSON (no newline, or
    cut mid-object) is a crash mid-write: it lands in ``truncated``.  Any other bad line
    raises ValueError naming its line number (the file is not ours to guess at)."""
    j = Journal()
    lines = text.split("\n")
    for i, line in enumerate(lines):
        if not line.strip():
            continue
        last = i == len(lines) - 1 or all(not rest.strip() for rest in lines[i + 1 :])
        try:
            d = json.loads(line)
            if not isinstance(d, dict):
                raise ValueError("not an object")
        except ValueError as exc:
            if last:
                j.truncated = line
                break
            raise ValueError(f"line {i + 1}: not a JSON object ({exc})") from None
        kind = d.get("record", "trial")
        if kind == "header":
            j.header = d
        elif kind == "start":
            j.started.append(int(d["trial"]))
        elif kind == "end":
            j.end = d
        elif kind == "trial":
            j.trials.append(d)
    return j


def trial_lines(text: str) -> list[str]:
    """The trial records' lines of a records file (header and markers skipped, a cut last
    line dropped)."""
    out = []
    for line in text.splitlines():
        if not line.strip():
            continue
        try:
            d = json.loads(line)
        except ValueError:
            continue  # a line cut short by a crash (only ever the last)
        if isinstance(d, dict) and d.get("record", "trial") == "trial":
            out.append(line)
    return out


def move_aside(path: Path, suffix: str) -> Path:
    """Rename ``path`` to ``<path>.<suffix>-<UTC stamp>`` (never deleted); the new name."""
    dest = path.with_name(f"{path.name}.{suffix}-{stamp()}")
    os.replace(path, dest)
    return dest


def drop_truncated(path: Path, journal: Journal) -> Path | None:
    """Cut a truncated last line off ``path``, keeping it in a file beside it; where it went."""
    if journal.truncated is None:
        return None
    text = path.read_text(encoding="utf-8")
    cut = text.rstrip("\n")
    keep = cut[: len(cut) - len(journal.truncated)]
    aside = path.with_name(f"{path.name}.truncated-{stamp()}")
    aside.write_text(journal.truncated, encoding="utf-8")
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(keep, encoding="utf-8")
    os.replace(tmp, path)
    return aside


class Writer:
    """Appends JSON lines to the records file, each fsynced before returning.

    A line goes to the OS in one ``write`` (a buffered text file splits a trial record,
    tens of kB with its paths, into 8 kB pieces), so a reader polling the file sees
    fewer half lines; it must still drop a cut last line (:func:`parse` does)."""

    def __init__(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self._fh = path.open("ab", buffering=0)

    def write(self, obj: dict[str, Any] | str) -> None:
        line = obj if isinstance(obj, str) else json.dumps(obj, separators=(",", ":"))
        data = memoryview((line + "\n").encode("utf-8"))
        while data:  # a regular file takes it all at once; a short write is finished here
            data = data[self._fh.write(data) :]
        os.fsync(self._fh.fileno())

    def close(self) -> None:
        self._fh.close()


def trial_json(r: TrialRecord) -> str:
    """One trial record as its journal line."""
    return json.dumps(dataclasses.asdict(r), separators=(",", ":"))


def trial_from_dict(d: dict[str, Any]) -> TrialRecord:
    """A journal trial record back as a :class:`TrialRecord` (unknown entries ignored)."""
    names = {f.name for f in dataclasses.fields(TrialRecord)}
    d = {k: v for k, v in d.items() if k in names}
    d["picks"] = [tuple(x) for x in d.get("picks", [])]
    d["passes"] = [tuple(x) for x in d.get("passes", [])]
    d["paths"] = {a: [tuple(s) for s in v] for a, v in d.get("paths", {}).items()}
    return TrialRecord(**d)
