"""The task state machine, driven by scripted hands (it does not care who moves them)."""

import collections

import pytest

from papac_net.task import Layout, Protocol, Task
from papac_net.task.table import balanced_targets, block_sizes

A, B = "a", "b"
UP = 0.1  # a lifted hand (above contact_height)


def make(trials=4, **proto):
    t = Task(Layout(), Protocol(inter_trial_s=0.0, block_pause_s=0.0, **proto), (A, B), trials=trials, seed=3)
    return t


def far():
    return (0.8, 0.8, 0.0)


def test_pick_by_contact_only_near_and_on_the_table():
    t = make()
    ev = t.step(0.0, {A: far(), B: far()})
    assert [e.kind for e in ev] == ["block_start", "trial_start"] and t.phase == "free"
    dx, dy = t.disc_x, t.disc_y
    assert t.step(0.01, {A: (dx + 0.06, dy, 0.0), B: far()}) == []  # just out of reach
    assert t.step(0.02, {A: (dx, dy, UP), B: far()}) == []  # lifted hands touch nothing
    ev = t.step(0.03, {A: (dx + 0.02, dy, 0.0), B: far()})
    assert [e.kind for e in ev] == ["pick"] and t.holder == A and t.phase == "held"
    # The disc follows its holder.
    t.step(0.04, {A: (0.1, 0.3, 0.0), B: far()})
    assert (t.disc_x, t.disc_y) == (0.1, 0.3)
    assert t.current.first_picker == A


def test_nearest_of_two_touching_hands_picks():
    t = make()
    t.step(0.0, {A: far(), B: far()})
    dx, dy = t.disc_x, t.disc_y
    t.step(0.01, {A: (dx + 0.04, dy, 0.0), B: (dx + 0.01, dy, 0.0)})
    assert t.holder == B


def test_pass_releases_where_lifted_and_the_other_completes():
    t = make()
    t.step(0.0, {A: far(), B: far()})
    t.step(0.01, {A: (t.disc_x, t.disc_y, 0.0), B: far()})
    t.step(0.02, {A: (0.3, 0.5, 0.0), B: far()})
    ev = t.step(0.03, {A: (0.3, 0.5, UP), B: far()})
    assert [e.kind for e in ev] == ["pass"] and t.phase == "free" and t.passed_by == A
    assert (t.disc_x, t.disc_y) == (0.3, 0.5)  # stays where it was released
    t.step(0.04, {A: (0.3, 0.1, 0.0), B: (0.31, 0.5, 0.0)})
    assert t.holder == B and t.received
    tx, ty = t.target_x, t.target_y
    ev = t.step(0.05, {A: (0.3, 0.1, 0.0), B: (tx, ty, 0.0)})
    assert [e.kind for e in ev][:1] == ["complete"]
    rec = t.records[0]
    assert rec.completed and rec.first_picker == A and rec.completed_by == B
    assert [p[1] for p in rec.passes] == [A] and [p[1] for p in rec.picks] == [A, B]
    assert rec.duration == pytest.approx(0.05)


def test_completion_at_target_then_next_trial_after_the_pause():
    t = Task(Layout(), Protocol(blocks=1, inter_trial_s=0.5, block_pause_s=0.0), (A, B), trials=2, seed=1)
    t.step(0.0, {A: far(), B: far()})
    t.step(0.1, {A: (t.disc_x, t.disc_y, 0.0), B: far()})
    ev = t.step(0.2, {A: (t.target_x, t.target_y, 0.0), B: far()})
    assert "complete" in [e.kind for e in ev] and t.phase == "idle"
    assert t.step(0.6, {A: far(), B: far()}) == []
    ev = t.step(0.71, {A: far(), B: far()})
    assert [e.kind for e in ev] == ["trial_start"] and t.trial == 1


def _run_scripted(t, n):
    """Actor A picks up and delivers every disc instantly."""
    clock = 0.0
    while not t.done:
        clock += 0.01
        t.step(clock, {A: (t.disc_x, t.disc_y, 0.0), B: far()})
        clock += 0.01
        t.step(clock, {A: (t.target_x, t.target_y, 0.0), B: far()})
    return clock


def test_side_switch_between_blocks_and_session_end():
    t = make(trials=6, blocks=2)
    _run_scripted(t, 6)
    assert len(t.records) == 6 and t.trials_completed == 6 and t.done
    sides = [r.sides[A] for r in t.records]
    assert sides == ["A"] * 3 + ["B"] * 3
    assert [r.block for r in t.records] == [0, 0, 0, 1, 1, 1]


def test_no_switch_when_disabled():
    t = make(trials=4, blocks=2, switch_sides=False)
    _run_scripted(t, 4)
    assert {r.sides[A] for r in t.records} == {"A"}


def test_stuck_trial_is_abandoned_not_hung():
    t = Task(Layout(), Protocol(inter_trial_s=0.0, block_pause_s=0.0, max_trial_s=1.0), (A, B), trials=1)
    ev = []
    for i in range(200):
        ev += t.step(i * 0.01, {A: far(), B: far()})
    kinds = [e.kind for e in ev]
    assert "abandon" in kinds and "session_end" in kinds and t.done
    assert not t.records[0].completed


def test_targets_balanced_and_blocks_split():
    import random

    seq = balanced_targets(150, 5, random.Random(0))
    assert collections.Counter(seq) == {i: 30 for i in range(5)}
    assert seq != sorted(seq)
    assert block_sizes(300, 2) == [150, 150] and block_sizes(31, 2) == [16, 15]
    t = Task(Layout(), Protocol(), (A, B), seed=2)
    assert t.trials_total == 300
    per_block = collections.Counter((b, tg) for b, tg in t.schedule)
    assert set(per_block.values()) == {30}


def test_the_supervisors_records_reader_sees_every_append(tmp_path):
    """``demo.read_records`` re-reads only when the file changed, and never misses a change."""
    from papac_net.demo import read_records
    from papac_net.model import ModelParams
    from papac_net.nodes.task_node import record_to_json
    from papac_net.sim import run_sim
    from papac_net.task import load_task_config

    recs = run_sim(ModelParams(), load_task_config(None), trials=3, seed=1).records
    path = tmp_path / "trials.jsonl"
    assert read_records(path) == []
    path.write_text(record_to_json(recs[0]) + "\n")
    assert [r.trial for r in read_records(path)] == [0]
    assert [r.trial for r in read_records(path)] == [0]  # unchanged: the cached parse
    with path.open("a") as f:
        f.write(record_to_json(recs[1]) + "\n" + record_to_json(recs[2]) + "\n")
    assert [r.trial for r in read_records(path)] == [0, 1, 2]
