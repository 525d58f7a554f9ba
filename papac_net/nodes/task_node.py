"""``papac task``: the authoritative task, fed by hand positions from the network.

Hands: the agent's from ``hand/<agent>/actual``, the co-actor's from
``tracker/<actor>/hand``.  A hand whose last sample is older than ``--stale`` is not on
the table (it cannot pick up; a disc it holds stays where it was).  The session starts
once every actor's hand has been seen.  Each trial's record is appended to ``--records``
(JSON lines, flushed and fsynced) the moment it ends, so a crash loses at most the trial
in progress.  Exits 0 when the session is over.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import time
from pathlib import Path
from typing import Any

from papac_net.nodes.node import Node, setup_logging
from papac_net.task import Task, load_task_config
from papac_net.task.record import TrialRecord
from papac_net.task.view import state_fields
from papac_net.wire import contract as c
from papac_net.wire.codec import Outbox
from papac_net.wire.session import add_zenoh_args

STATE_PERIOD_S = 1 / 60


def add_args(p: argparse.ArgumentParser) -> None:
    add_zenoh_args(p)
    p.add_argument("--agent", default="papac", help="the agent's id (hand from hand/<id>/actual)")
    p.add_argument("--actor", default="human", help="the co-actor's id (hand from tracker/<id>/hand)")
    p.add_argument("--trials", type=int, default=None, help="trials in all (default: the protocol's)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--layout", type=Path, default=None)
    p.add_argument("--records", type=Path, default=Path("trials.jsonl"), help="JSON lines, one per trial")
    p.add_argument("--rate", type=float, default=250.0, help="rule evaluation rate (Hz)")
    p.add_argument("--stale", type=float, default=0.5, help="a hand sample older than this is gone (s)")
    p.add_argument("-v", "--verbose", action="store_true")


def record_to_json(r: TrialRecord) -> str:
    return json.dumps(dataclasses.asdict(r), separators=(",", ":"))


def record_from_json(line: str) -> TrialRecord:
    d = json.loads(line)
    d["picks"] = [tuple(x) for x in d["picks"]]
    d["passes"] = [tuple(x) for x in d["passes"]]
    d["paths"] = {a: [tuple(s) for s in v] for a, v in d["paths"].items()}
    return TrialRecord(**d)


def run(args: argparse.Namespace) -> int:
    setup_logging(args.verbose)
    cfg = load_task_config(args.layout)
    node = Node(args, "task", "table")
    table = args.table
    actors = (c.validate_id(args.agent, "agent"), c.validate_id(args.actor, "actor"))
    task = Task(cfg.layout, cfg.protocol, actors, trials=args.trials, seed=args.seed)
    hands: dict[str, tuple[float, float, float]] = {}
    seen_at: dict[str, float] = {}

    def on_hand(actor: str):
        def cb(key: str, msg: Any) -> None:
            p = msg.p
            hands[actor] = (p[0], p[1], p[2])
            seen_at[actor] = time.monotonic()

        return cb

    node.subscribe(c.Kind.HAND_ACTUAL, c.hand_actual_key(table, actors[0]), on_hand(actors[0]))
    node.subscribe(c.Kind.TRACKER_HAND, c.tracker_hand_key(table, actors[1]), on_hand(actors[1]))
    state_out = node.outbox(c.Kind.TASK_STATE, c.task_state_key(table))
    events_out = node.outbox(c.Kind.TASK_EVENTS, c.task_events_key(table))
    layout_msg = {"layout": dataclasses.asdict(cfg.layout), "protocol": dataclasses.asdict(cfg.protocol)}
    layout_box = Outbox(c.Kind.TASK_LAYOUT)
    queryable = node.session.declare_queryable(
        c.task_layout_key(table), lambda q: q.reply(q.key_expr, layout_box.encode(**layout_msg))
    )

    args.records.parent.mkdir(parents=True, exist_ok=True)
    records = args.records.open("a", encoding="utf-8")
    period = 1.0 / args.rate
    next_t = next_state = time.monotonic()
    waiting_logged = 0.0
    started = False
    node.log.info("task on table %r: %d trials, actors %s", table, task.trials_total, actors)
    try:
        while not node.stopping.is_set():
            now = time.monotonic()
            fresh = {a: hands[a] for a in actors if a in hands and now - seen_at[a] <= args.stale}
            events = []
            if not started:
                if len(fresh) == len(actors):
                    started = True
                    node.log.info("all actors present: session starts")
                elif now - waiting_logged > 5.0:
                    waiting_logged = now
                    node.log.info("waiting for hands of %s", [a for a in actors if a not in fresh])
            if started:
                events = task.step(now, fresh)
            for ev in events:
                body: dict[str, Any] = {"kind": ev.kind, "trial": ev.trial, "actor": ev.actor}
                if ev.kind in ("pick", "pass", "complete", "trial_start"):
                    body["p"] = [ev.x, ev.y, 0.0]
                events_out.send(**body)
                if ev.kind in ("complete", "abandon"):
                    records.write(record_to_json(task.records[-1]) + "\n")
                    records.flush()
                    os.fsync(records.fileno())
            if events or now >= next_state:
                next_state = now + STATE_PERIOD_S
                state_out.send(**state_fields(task, fresh))
            node.publish_status(now)
            if task.done:
                node.log.info("session over: %d of %d trials completed", task.trials_completed, task.trials_total)
                time.sleep(0.3)  # let the last state and events reach the peers
                return 0
            next_t += period
            if next_t < now - 10 * period:  # fell far behind (suspended): do not burst
                next_t = now
            node.sleep_until(next_t)
        return 0  # stopped by SIGINT/SIGTERM: a clean stop
    finally:
        records.close()
        queryable.undeclare()
        node.close()
