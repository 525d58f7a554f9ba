"""Resumable sessions, pure parts: the trial plan, the journal, the metadata files."""

from __future__ import annotations

import json
import threading

import pytest

from papac_net.config import load_toml
from papac_net.model import ModelParams
from papac_net.sim import SimResult, summarise
from papac_net.task import Layout, Protocol, Task, load_task_config
from papac_net.task import journal as jr
from papac_net.task.session_info import to_toml
from papac_net.task.table import session_plan, sides_at

A, B = "papac", "human"
AWAY = {A: (0.3, 0.15, 0.5), B: (0.3, 0.686, 0.5)}  # hands lifted: every trial is abandoned


def run_all(task: Task) -> list:
    """Step ``task`` to its end with nobody touching the disc (each trial abandoned)."""
    t = 0.0
    while not task.done:
        task.step(t, AWAY)
        t += 0.05
        assert t < 1e4
    return task.records


PROTO = Protocol(blocks=2, trials_per_block=3, inter_trial_s=0.0, block_pause_s=0.2, max_trial_s=0.1)


def sig(r) -> tuple:
    return (r.trial, r.block, r.target, r.disc_y, tuple(sorted(r.sides.items())))


@pytest.mark.parametrize("k", [0, 1, 2, 3, 5])
def test_a_session_started_at_trial_k_runs_the_same_trials(k):
    full = run_all(Task(Layout(), PROTO, (A, B), trials=6, seed=4))
    resumed = run_all(Task(Layout(), PROTO, (A, B), trials=6, seed=4, start_at=k, retry_trial=k))
    assert [sig(r) for r in resumed] == [sig(r) for r in full[k:]]
    assert [r.retry for r in resumed] == [True] + [False] * (len(resumed) - 1)


def test_the_plan_is_pure_and_seeded():
    lay = Layout()
    assert session_plan(lay, PROTO, 6, seed=1) == session_plan(lay, PROTO, 6, seed=1)
    assert session_plan(lay, PROTO, 6, seed=1) != session_plan(lay, PROTO, 6, seed=2)
    # Sides switch between blocks, and back.
    assert sides_at((A, B), PROTO, 0) == {A: "A", B: "B"}
    assert sides_at((A, B), PROTO, 1) == {A: "B", B: "A"}
    assert sides_at((A, B), PROTO, 2) == {A: "A", B: "B"}


def test_practice_trials_come_first_marked_and_leave_the_experimental_sequence_alone():
    lay = Layout()
    plain = session_plan(lay, PROTO, 6, seed=3)
    with_practice = session_plan(lay, Protocol(**{**_fields(PROTO), "practice_trials": 2}), 6, seed=3)
    assert with_practice.practice == 2 and len(with_practice.schedule) == 8
    assert with_practice.schedule[2:] == plain.schedule
    recs = run_all(Task(lay, Protocol(**{**_fields(PROTO), "practice_trials": 2}), (A, B), trials=6, seed=3))
    assert [r.practice for r in recs] == [True, True] + [False] * 6
    res = SimResult(3, 6, "x", recs, {}, 1.0, actors=(A, B))
    assert summarise(res)["trials_requested"] == 6
    recs[0].completed = True  # a completed practice trial is not a completed trial
    assert summarise(res)["trials_completed"] == 0


def _fields(p: Protocol) -> dict:
    return {f: getattr(p, f) for f in p.__dataclass_fields__}


def _header(**over):
    cfg = load_task_config()
    kw = dict(seed=1, trials=4, actors=(A, B), layout=cfg.layout, protocol=cfg.protocol, table="t")
    return jr.make_header(**{**kw, **over})


def test_headers_name_what_differs():
    h = _header()
    assert jr.differences(h, _header()) == []  # a new session id and start time are not differences
    assert jr.differences(h, _header(seed=2)) == ["seed"]
    assert jr.differences(h, _header(actors=(A, "bob"), participant="P07")) == ["actors", "participant"]
    other = load_task_config().protocol.__class__(blocks=3)
    assert "protocol.blocks" in jr.differences(h, _header(protocol=other))


def test_journal_reads_header_markers_trials_and_a_cut_last_line(tmp_path):
    h = _header()
    rec = {"trial": 0, "block": 0, "target": 1, "disc_y": 0.4, "sides": {}, "t_start": 1.0, "completed": True}
    text = "\n".join(json.dumps(x) for x in (h, {"record": "start", "trial": 0}, rec, {"record": "start", "trial": 1}))
    j = jr.parse(text + '\n{"trial": 1, "blo')
    assert j.header == h and j.next_trial() == 1 and j.interrupted() == 1 and j.completed() == 1
    assert j.truncated == '{"trial": 1, "blo'
    path = tmp_path / "trials.jsonl"
    path.write_text(text + '\n{"trial": 1, "blo')
    aside = jr.drop_truncated(path, j)
    assert aside.read_text() == '{"trial": 1, "blo'
    assert path.read_text() == text + "\n"
    assert jr.parse(path.read_text()).truncated is None
    with pytest.raises(ValueError, match="line 2"):
        jr.parse(text.replace('{"record": "start", "trial": 0}', "{oops"))
    assert [json.loads(x)["trial"] for x in jr.trial_lines(text)] == [0]


def test_defaults_written_out_as_toml_load_back_equal(tmp_path):
    for obj, cls in ((ModelParams(), ModelParams), (load_task_config(), type(load_task_config()))):
        p = tmp_path / "x.toml"
        p.write_text(to_toml(obj))
        assert load_toml(cls, p) == obj


def test_abort_ends_the_session_between_trials_only():
    t = Task(Layout(), PROTO, (A, B), trials=6, seed=4)
    t.step(0.0, AWAY)  # trial 0 starts
    with pytest.raises(RuntimeError):
        t.abort(0.01)
    now = 0.0
    while t.phase != "idle":
        now += 0.05
        t.step(now, AWAY)
        assert now < 5
    ev = t.abort(now)
    assert [e.kind for e in ev] == ["session_end"] and t.done and len(t.records) == 1
    assert t.abort(now + 0.1) == [] and t.step(now + 0.2, AWAY) == []


def test_a_reader_polling_while_the_task_writes_sees_whole_records_only(tmp_path):
    """The tests' reader and the task's writer, side by side: a trial record with its
    paths is tens of kB, and a poll that lands mid-line must leave that line out."""
    from netutil import records

    path = tmp_path / "trials.jsonl"
    w = jr.Writer(path)
    w.write(_header())
    path_xy = [[float(i), 0.123456789, 0.987654321, 0.0] for i in range(1500)]  # ~60 kB a line
    n = 120

    def write_all() -> None:
        for k in range(n):
            w.write({"trial": k, "completed": True, "human_path": path_xy})

    t = threading.Thread(target=write_all)
    t.start()
    seen = []
    while t.is_alive():
        seen.append(len(records(path)))
    t.join()
    w.close()
    seen.append(len(records(path)))
    assert seen == sorted(seen) and seen[-1] == n
    assert len(set(seen)) > 2, "the reader never ran while the writer did"
