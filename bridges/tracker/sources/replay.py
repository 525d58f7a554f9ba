"""Replay a recorded file of hand samples at its original timing.

The file is CSV with a header naming at least ``t_s``, ``actor``, ``x_m``, ``y_m`` and
``z_m`` (``papac sim --out`` writes ``paths.csv`` in this form, with an extra ``trial``
column).  Rows must be in time order per file; the first row's time is the start.
"""

from __future__ import annotations

import argparse
import csv
import math
from collections import Counter
from pathlib import Path

from bridges.tracker.sources.base import Sample, World
from papac_net.argtypes import input_file

REQUIRED = ("t_s", "actor", "x_m", "y_m", "z_m")


class ReplaySource:
    """Samples from a file, released when their (relative) time has come."""

    name = "replay"

    def __init__(
        self, path: str | Path, actor: str | None = None, loop: bool = False, rename_to: str | None = None
    ) -> None:
        """``actor``: replay only this actor's rows; ``rename_to``: publish them under this name.

        ValueError names the file, the line and what is wrong with it."""
        self.rejected: Counter[str] = Counter()  # a bad file is refused whole, before the first sample
        self.input_key = f"file/{Path(path).name}"
        self.rows: list[tuple[float, Sample]] = []
        with Path(path).open(newline="") as fh:
            reader = csv.DictReader(fh)
            missing = [c for c in REQUIRED if c not in (reader.fieldnames or [])]
            if missing:
                raise ValueError(f"{path}: missing column(s) {', '.join(missing)}")
            for i, row in enumerate(reader, start=2):
                if actor is not None and row["actor"] != actor:
                    continue
                if None in row.values():
                    raise ValueError(
                        f"{path}:{i}: short row, {len([v for v in row.values() if v is not None])} "
                        f"of {len(row)} columns"
                    )
                try:
                    t = float(row["t_s"])
                    p = (float(row["x_m"]), float(row["y_m"]), float(row["z_m"]))
                except ValueError:
                    raise ValueError(f"{path}:{i}: not a number in {row}") from None
                if not all(math.isfinite(v) for v in (t, *p)):
                    raise ValueError(f"{path}:{i}: non-finite value")
                if self.rows and t < self.rows[-1][0]:
                    raise ValueError(f"{path}:{i}: time goes backwards ({t} after {self.rows[-1][0]})")
                self.rows.append((t, Sample(rename_to or row["actor"], p)))
        if not self.rows:
            which = f" for actor {actor!r} (--from-actor names the file's actor)" if actor else ""
            raise ValueError(f"{path}: no samples{which}")
        self.loop = loop
        self._t0_file = self.rows[0][0]
        self._t0: float | None = None
        self._i = 0

    @property
    def finished(self) -> bool:
        return not self.loop and self._i >= len(self.rows)

    def poll(self, now: float, world: World) -> list[Sample]:
        if self._t0 is None:
            self._t0 = now
        out: list[Sample] = []
        elapsed = now - self._t0
        while self._i < len(self.rows) and self.rows[self._i][0] - self._t0_file <= elapsed:
            out.append(self.rows[self._i][1])
            self._i += 1
        if self._i >= len(self.rows) and self.loop:
            self._i, self._t0 = 0, now
        return out

    def close(self) -> None:
        pass


def add_args(g: argparse._ArgumentGroup) -> None:
    """``--source replay`` options."""
    g.add_argument("--file", type=input_file, default=None, help="replay: CSV with t_s, actor, x_m, y_m, z_m")
    g.add_argument("--loop", action="store_true", help="replay: start again at the end")
    g.add_argument(
        "--from-actor",
        default=None,
        help="replay: the file's actor to replay as --actor (default: --actor; `papac sim --out` names the "
        "simulated person `partner`)",
    )


def make(args: argparse.Namespace) -> ReplaySource:
    """The ``papac.tracker_sources`` plug-in ``replay``: a recorded CSV, in its own time."""
    if args.file is None:
        raise ValueError("needs --file")
    return ReplaySource(args.file, actor=args.from_actor or args.actor, loop=args.loop, rename_to=args.actor)
