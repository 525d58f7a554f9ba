"""``papac export``: a run's trial records as the sim's CSV files, header lines skipped."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from papac_net.model import ModelParams
from papac_net.nodes.task_node import record_to_json
from papac_net.runs import RunError, load_records
from papac_net.sim import run_sim
from papac_net.task import load_task_config
from papac_net.task.record import write_paths_csv, write_trials_csv


@pytest.fixture(scope="module")
def sim_records():
    return run_sim(ModelParams(), load_task_config(None), trials=4, seed=3).records


def _write_run(folder, records):
    folder.mkdir()
    # The task's journal: a header, a marker as each trial starts, the records, the end.
    lines = [json.dumps({"record": "header", "seed": 3, "trials": len(records)})]
    for i, r in enumerate(records):
        lines.append(json.dumps({"record": "start", "trial": r.trial}))
        d = json.loads(record_to_json(r))
        d.update(operator_note=f"n{i}")  # a field TrialRecord has no place for
        lines.append(json.dumps(d))
    lines.append(json.dumps({"record": "end", "reason": "completed"}))
    (folder / "trials.jsonl").write_text("\n".join(lines) + "\n\n")


def test_export_writes_exactly_what_the_sim_writes(sim_records, tmp_path):
    _write_run(tmp_path / "run", sim_records)
    want = tmp_path / "want"
    want.mkdir()
    write_trials_csv(want / "trials.csv", sim_records)
    write_paths_csv(want / "paths.csv", sim_records)
    out = tmp_path / "csv"
    res = subprocess.run(
        [sys.executable, "-m", "papac_net.cli", "export", str(tmp_path / "run"), "--csv", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 0, res.stderr
    assert "(4 trials)" in res.stdout
    for name in ("trials.csv", "paths.csv"):
        assert (out / name).read_bytes() == (want / name).read_bytes(), name
    recs = load_records(tmp_path / "run" / "trials.jsonl")
    assert len(recs.headers) == 2 and [e["operator_note"] for e in recs.extra] == ["n0", "n1", "n2", "n3"]


def test_a_broken_line_is_an_error_naming_it(sim_records, tmp_path):
    path = tmp_path / "trials.jsonl"
    path.write_text(record_to_json(sim_records[0]) + "\n{not json\n" + record_to_json(sim_records[1]) + "\n")
    with pytest.raises(RunError, match=r"trials.jsonl: line 2: not a JSON object"):
        load_records(path)
    path.write_text(json.dumps({"trial": 0, "block": 0}) + "\n")
    with pytest.raises(RunError, match=r"trial record 1 is not one"):
        load_records(path)
    res = subprocess.run(
        [sys.executable, "-m", "papac_net.cli", "export", str(tmp_path / "nowhere"), "--csv", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode != 0 and "no such records file" in res.stderr and "Traceback" not in res.stderr
