"""``papac export``: a networked run's trial records as the CSV files ``papac sim --out`` writes.

``trials.csv`` (one row per trial) and ``paths.csv`` (every hand sample), written by
the same writers as the sim's (:mod:`papac_net.task.record`).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from papac_net.argtypes import output_dir
from papac_net.runs import RunError, load_records
from papac_net.task.record import write_paths_csv, write_trials_csv


def export_csv(run: Path, out: Path) -> tuple[Path, Path, int]:
    """Write ``out/trials.csv`` and ``out/paths.csv`` from ``run`` (a run folder or its
    records file); returns both paths and the number of trials."""
    recs = load_records(run)
    out.mkdir(parents=True, exist_ok=True)
    trials, paths = out / "trials.csv", out / "paths.csv"
    write_trials_csv(trials, recs.trials)
    write_paths_csv(paths, recs.trials)
    return trials, paths, len(recs.trials)


def add_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("run", type=Path, help="a run folder (papac demo --out) or its trials.jsonl")
    p.add_argument("--csv", type=output_dir, required=True, metavar="DIR", help="write trials.csv and paths.csv here")


def run(args: argparse.Namespace) -> int:
    try:
        trials, paths, n = export_csv(args.run, args.csv)
    except RunError as e:
        raise SystemExit(f"error: {e}") from None
    print(f"wrote {trials} and {paths} ({n} trials)")
    return 0
