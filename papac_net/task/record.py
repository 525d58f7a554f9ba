"""What one trial leaves behind: who did what, when, and where each hand went."""

from __future__ import annotations

import csv
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

CSV_FIELDS = (
    "trial",
    "block",
    "target",
    "disc_y",
    "side_of",
    "first_picker",
    "picks",
    "passes",
    "passers",
    "completed",
    "completed_by",
    "t_start_s",
    "t_first_pick_s",
    "t_end_s",
    "duration_s",
    "practice",
    "retry",
    "t_start_utc",
    "t_end_utc",
)


@dataclass(slots=True)
class TrialRecord:
    """One trial.  Times in s on the task's clock; positions in m, table frame."""

    trial: int
    block: int
    target: int
    disc_y: float
    sides: dict[str, str]
    t_start: float
    first_picker: str | None = None
    t_first_pick: float | None = None
    picks: list[tuple[float, str]] = field(default_factory=list)
    passes: list[tuple[float, str, float, float]] = field(default_factory=list)  # t, actor, x, y
    completed: bool = False
    completed_by: str | None = None
    t_end: float | None = None
    paths: dict[str, list[tuple[float, float, float, float]]] = field(default_factory=dict)
    practice: bool = False  # a practice trial: recorded, left out of the figures
    retry: bool = False  # run again after the session was interrupted during it
    t_start_utc: str | None = None  # wall clock, ISO 8601 UTC (set by the task node)
    t_end_utc: str | None = None

    @property
    def duration(self) -> float | None:
        """Disc appearance to completion (s); None while running."""
        return None if self.t_end is None else self.t_end - self.t_start

    def row(self) -> dict[str, object]:
        """The trial as one flat CSV row."""
        return {
            "trial": self.trial,
            "block": self.block,
            "target": self.target,
            "disc_y": round(self.disc_y, 4),
            "side_of": ";".join(f"{a}:{s}" for a, s in sorted(self.sides.items())),
            "first_picker": self.first_picker or "",
            "picks": len(self.picks),
            "passes": len(self.passes),
            "passers": ";".join(p[1] for p in self.passes),
            "completed": int(self.completed),
            "completed_by": self.completed_by or "",
            "t_start_s": round(self.t_start, 4),
            "t_first_pick_s": "" if self.t_first_pick is None else round(self.t_first_pick, 4),
            "t_end_s": "" if self.t_end is None else round(self.t_end, 4),
            "duration_s": "" if self.duration is None else round(self.duration, 4),
            "practice": int(self.practice),
            "retry": int(self.retry),
            "t_start_utc": self.t_start_utc or "",
            "t_end_utc": self.t_end_utc or "",
        }


def write_trials_csv(path: Path, records: Iterable[TrialRecord]) -> None:
    """Write one row per trial."""
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=CSV_FIELDS)
        w.writeheader()
        for r in records:
            w.writerow(r.row())


def write_paths_csv(path: Path, records: Iterable[TrialRecord]) -> None:
    """Write every recorded hand sample: trial, actor, t (s), x, y, z (m)."""
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(("trial", "actor", "t_s", "x_m", "y_m", "z_m"))
        for r in records:
            for actor, samples in sorted(r.paths.items()):
                for t, x, y, z in samples:
                    w.writerow((r.trial, actor, f"{t:.4f}", f"{x:.4f}", f"{y:.4f}", f"{z:.4f}"))
