"""Reading what a networked run left: the task's trial records (JSON lines).

A run folder (``papac demo --out``) holds ``trials.jsonl``, the task's journal
(docs/sessions.md): a header, a marker as each trial starts, one record per trial
(:func:`papac_net.nodes.task_node.record_to_json`) and an end marker.  Fields of a trial
record that :class:`TrialRecord` has no place for are kept in :attr:`RunRecords.extra`.
"""

from __future__ import annotations

import csv
import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from papac_net.nodes.task_node import record_from_json
from papac_net.task import journal as jr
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
    """Every trial record of a run folder or records file, read as the task's journal
    (:mod:`papac_net.task.journal`: header and markers set aside, a last line cut by a
    crash dropped).  Any other bad line is a :class:`RunError` naming it: a records file
    is never silently half-read."""
    path = records_path(run)
    try:
        journal = jr.parse(path.read_text(encoding="utf-8"))
    except ValueError as e:
        raise RunError(f"{path}: {e}") from None
    out = RunRecords(path)
    out.headers = [d for d in (journal.header, journal.end) if d]
    for n, d in enumerate(journal.trials):
        known = {k: v for k, v in d.items() if k in _FIELDS}
        try:
            out.trials.append(record_from_json(json.dumps(known)))
        except (TypeError, KeyError, ValueError) as e:
            raise RunError(f"{path}: trial record {n + 1} is not one ({e})") from None
        out.extra.append({k: v for k, v in d.items() if k not in _FIELDS and k != "record"})
    return out


def _opt(value: str) -> float | None:
    return float(value) if value != "" else None


def load_csv_run(folder: Path) -> RunRecords:
    """A ``papac sim --out`` folder (trials.csv, paths.csv) back as trial records.

    The CSV keeps less than the JSON lines: the first pick's time and actor, who passed
    but not when or where.  Those come back as a pick ``(t_first_pick, first_picker)``
    and passes ``(nan, passer, nan, nan)``; figures that need the rest skip such trials.
    """
    folder = Path(folder)
    tpath, ppath = folder / "trials.csv", folder / "paths.csv"
    if not tpath.is_file():
        raise RunError(f"{tpath}: no such file")
    out = RunRecords(tpath)
    by_trial: dict[int, TrialRecord] = {}
    nan = float("nan")
    with tpath.open(newline="") as fh:
        for n, row in enumerate(csv.DictReader(fh), 2):
            try:
                sides = dict(kv.split(":", 1) for kv in row["side_of"].split(";") if kv)
                first, t_first = row["first_picker"] or None, _opt(row["t_first_pick_s"])
                r = TrialRecord(
                    trial=int(row["trial"]),
                    block=int(row["block"]),
                    target=int(row["target"]),
                    disc_y=float(row["disc_y"]),
                    sides=sides,
                    t_start=float(row["t_start_s"]),
                    first_picker=first,
                    t_first_pick=t_first,
                    picks=[(t_first, first)] if first is not None and t_first is not None else [],
                    passes=[(nan, a, nan, nan) for a in row["passers"].split(";") if a],
                    completed=row["completed"] == "1",
                    completed_by=row["completed_by"] or None,
                    t_end=_opt(row["t_end_s"]),
                )
            except (KeyError, ValueError, TypeError) as e:
                raise RunError(f"{tpath}:{n}: not a trial row ({e})") from None
            by_trial[r.trial] = r
            out.trials.append(r)
            out.extra.append({})
    if ppath.is_file():
        with ppath.open(newline="") as fh:
            for n, row in enumerate(csv.DictReader(fh), 2):
                try:
                    r = by_trial[int(row["trial"])]
                    sample = (float(row["t_s"]), float(row["x_m"]), float(row["y_m"]), float(row["z_m"]))
                except (KeyError, ValueError, TypeError) as e:
                    raise RunError(f"{ppath}:{n}: not a path row ({e})") from None
                r.paths.setdefault(row["actor"], []).append(sample)
    return out


def load_run(run: Path) -> RunRecords:
    """Trial records from a records file, a run folder (``trials.jsonl``) or a
    ``papac sim --out`` folder (``trials.csv``)."""
    run = Path(run)
    if run.is_dir() and not (run / RECORDS_NAME).is_file() and (run / "trials.csv").is_file():
        return load_csv_run(run)
    if run.is_file() and run.suffix == ".csv":
        return load_csv_run(run.parent)
    return load_records(run)
