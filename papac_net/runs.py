"""Reading what a networked run left: the task's trial records (JSON lines).

A run folder (``papac demo --out``) holds ``trials.jsonl``; each line is one trial
record (:func:`papac_net.nodes.task_node.record_to_json`).  Lines that are not trial
records (a header, ``"header": true``, or anything without a ``"trial"``) are skipped,
and fields this version does not know (``practice``, ``retry``, ...) are kept in
:attr:`RunRecords.extra` but do not reach :class:`TrialRecord`.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from papac_net.nodes.task_node import record_from_json
from papac_net.task.record import TrialRecord

RECORDS_NAME = "trials.jsonl"
_FIELDS = frozenset(f.name for f in dataclasses.fields(TrialRecord))


class RunError(ValueError):
    """A run folder or records file that cannot be read; the message says where and why."""


@dataclass
class RunRecords:
    """The trials of one run, in file order; ``extra[i]`` the fields of trial i that
    :class:`TrialRecord` has no place for; ``headers`` the non-trial lines."""

    path: Path
    trials: list[TrialRecord] = field(default_factory=list)
    extra: list[dict[str, Any]] = field(default_factory=list)
    headers: list[dict[str, Any]] = field(default_factory=list)


def records_path(run: Path) -> Path:
    """``run`` itself if it is a file, else its ``trials.jsonl``."""
    run = Path(run)
    if run.is_dir():
        run = run / RECORDS_NAME
    if not run.is_file():
        raise RunError(f"{run}: no such records file")
    return run


def load_records(run: Path) -> RunRecords:
    """Every trial record of a run folder or records file (see the module docstring).
    A line that is not JSON, or a trial line that does not make a record, is a
    :class:`RunError` naming the line: a records file is never silently half-read."""
    path = records_path(run)
    out = RunRecords(path)
    for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        if not line.strip():
            continue
        try:
            d = json.loads(line)
        except json.JSONDecodeError as e:
            raise RunError(f"{path}:{n}: not JSON ({e.msg})") from None
        if not isinstance(d, dict) or "trial" not in d or d.get("header"):
            out.headers.append(d if isinstance(d, dict) else {"value": d})
            continue
        known = {k: v for k, v in d.items() if k in _FIELDS}
        try:
            out.trials.append(record_from_json(json.dumps(known)))
        except (TypeError, KeyError, ValueError) as e:
            raise RunError(f"{path}:{n}: not a trial record ({e})") from None
        out.extra.append({k: v for k, v in d.items() if k not in _FIELDS})
    return out
