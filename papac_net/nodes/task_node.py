"""``papac task``: the authoritative task, fed by hand positions from the network.

Hands: the agent's from ``hand/<agent>/actual``, the co-actor's from
``tracker/<actor>/hand``.  A hand whose last sample is older than ``--stale`` is not on
the table (it cannot pick up; a disc it holds stays where it was).  The session starts
once every actor's hand has been seen.  ``--records`` is the session's journal
(:mod:`papac_net.task.journal`): a header, then each trial's record the moment it ends
(flushed and fsynced), so a crash loses at most the trial in progress.  Started again
with the same command, the task resumes at the first trial not recorded, running the
interrupted one again (marked ``retry``).  ``task/control`` commands (pause, resume,
abort) are obeyed between trials.  Exits 0 when the session is over (or aborted), 2 when
the records file belongs to another session.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import sys
import threading
import time
from pathlib import Path
from typing import Any

from papac_net.argtypes import float_in, identifier, input_file, int_in, output_file
from papac_net.nodes.node import Node, setup_logging
from papac_net.task import Task, load_task_config
from papac_net.task import journal as jr
from papac_net.task.layout import default_layout_path
from papac_net.task.record import TrialRecord
from papac_net.task.session_info import write_config_copy, write_session_json
from papac_net.task.view import state_fields
from papac_net.wire import contract as c
from papac_net.wire.codec import Outbox
from papac_net.wire.session import add_zenoh_args

STATE_PERIOD_S = 1 / 60


def add_study_args(p: argparse.ArgumentParser) -> None:
    """``--participant`` and ``--condition`` (also on ``papac demo``)."""
    p.add_argument("--participant", type=identifier, default=None, help="participant id, stored in the header")
    p.add_argument("--condition", type=identifier, default=None, help="condition id, stored in the header")


def add_args(p: argparse.ArgumentParser) -> None:
    add_zenoh_args(p)
    p.add_argument("--agent", type=identifier, default="papac", help="the agent's id (hand from hand/<id>/actual)")
    p.add_argument("--actor", type=identifier, default="human", help="the co-actor's id (hand from tracker/<id>/hand)")
    p.add_argument("--trials", type=int_in(1), default=None, help="trials in all (default: the protocol's)")
    p.add_argument("--seed", type=int, default=0, help="seed of the session's targets, disc places and rest spots")
    p.add_argument("--layout", type=input_file, default=None, help="layout TOML (default: the shipped one)")
    p.add_argument(
        "--records", type=output_file, default=Path("trials.jsonl"), help="the session's journal (JSON lines)"
    )
    p.add_argument("--rate", type=float_in(10, 2000), default=250.0, help="rule evaluation rate (Hz), 10..2000")
    p.add_argument(
        "--stale", type=float_in(0, 60, lo_open=True), default=0.5, help="a hand sample older than this is gone (s)"
    )
    add_study_args(p)
    p.add_argument(
        "--new-session",
        action="store_true",
        help="if --records holds another session, move it aside (renamed with a timestamp) and start afresh",
    )
    p.add_argument(
        "--no-session-file",
        action="store_true",
        help="do not write session.json and layout.toml beside the records (papac demo writes its own)",
    )
    p.add_argument("-v", "--verbose", action="store_true", help="log at debug level")


def record_to_json(r: TrialRecord) -> str:
    """A trial record as its records-file line."""
    return jr.trial_json(r)


def record_from_json(line: str) -> TrialRecord:
    """A records-file trial line back as a :class:`TrialRecord` (see :func:`read_trials`
    for whole files, which skips the header and markers)."""
    return jr.trial_from_dict(json.loads(line))


def read_trials(path: Path) -> list[TrialRecord]:
    """Every trial record in a records file, in file order (header, markers and a line
    cut short by a crash skipped); [] when there is no file."""
    if not path.exists():
        return []
    return [record_from_json(line) for line in jr.trial_lines(path.read_text(encoding="utf-8"))]


class SessionRefused(Exception):
    """The records file cannot be resumed; the message says why and what to do."""


def open_journal(path: Path, header: dict[str, Any], new_session: bool, log: Any) -> tuple[dict[str, Any], jr.Journal]:
    """The header to run under and what ``path`` already holds: the file's own header
    and contents when it is this session (resume), else ``header`` and an empty journal
    (a new session; the header is not written yet).  ``new_session``: an existing file is
    moved aside first, whatever it holds.  Raises :class:`SessionRefused`."""
    if path.exists() and new_session:
        log.warning("moved the previous records to %s", jr.move_aside(path, "old"))
    if not path.exists() or path.stat().st_size == 0:
        return header, jr.Journal()
    try:
        journal = jr.parse(path.read_text(encoding="utf-8"))
    except (ValueError, UnicodeDecodeError) as exc:
        raise SessionRefused(f"{path} is not a records file ({exc}); use --new-session to move it aside") from None
    old = journal.header
    diff = ["header (none in the file)"] if old is None else jr.differences(old, header)
    if diff:
        raise SessionRefused(str(jr.SessionMismatch(path, diff)))
    if journal.end is not None and journal.end.get("reason") == "aborted":
        raise SessionRefused(f"{path}: this session was aborted; use --new-session to start another")
    aside = jr.drop_truncated(path, journal)
    if aside is not None:
        log.warning("%s: dropped a last line cut short by a crash (kept in %s)", path, aside)
    return old, journal  # type: ignore[return-value]


class Control:
    """Experimenter commands from ``task/control``, taken on the Zenoh thread and read
    by the loop; each is acknowledged on ``task/events`` when it arrives."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.paused = False
        self.aborted = False
        self.acks: list[tuple[str, str, str]] = []  # (event kind, by, note), published by the loop

    def on_message(self, key: str, msg: Any) -> None:
        ack = {"pause": "paused", "resume": "resumed", "abort": "aborted"}[msg.command]
        with self.lock:
            if msg.command == "pause":
                self.paused = True
            elif msg.command == "resume":
                self.paused = False
            else:
                self.aborted = True
            self.acks.append((ack, msg.by, msg.note or ""))

    def take_acks(self) -> list[tuple[str, str, str]]:
        with self.lock:
            acks, self.acks = self.acks, []
            return acks


def run(args: argparse.Namespace) -> int:
    setup_logging(args.verbose)
    cfg = load_task_config(args.layout)
    actors = (c.validate_id(args.agent, "agent"), c.validate_id(args.actor, "actor"))
    total = cfg.protocol.blocks * cfg.protocol.trials_per_block if args.trials is None else args.trials
    wanted = jr.make_header(
        seed=args.seed,
        trials=total,
        actors=actors,
        layout=cfg.layout,
        protocol=cfg.protocol,
        table=args.table,
        participant=args.participant,
        condition=args.condition,
    )
    log = logging.getLogger("papac.task")
    try:
        header, journal = open_journal(args.records, wanted, args.new_session, log)
    except SessionRefused as exc:
        print(f"papac task: {exc}", file=sys.stderr)
        return 2
    start_at, retry = journal.next_trial(), journal.interrupted()
    if journal.header is not None and start_at >= total:
        if journal.end is None:  # the last record made it, the end marker did not
            end = jr.Writer(args.records)
            end.write(
                {
                    "record": "end",
                    "reason": "completed",
                    "trials_recorded": len(journal.recorded),
                    "trials_completed": journal.completed(),
                    "t_utc": jr.utc_now(),
                }
            )
            end.close()
        log.info("session %s is complete: nothing to run", header["session"])
        return 0
    task = Task(
        cfg.layout,
        cfg.protocol,
        actors,
        trials=total,
        seed=args.seed,
        start_at=start_at,
        completed_before=journal.completed(),
        retry_trial=retry,
    )
    records = jr.Writer(args.records)
    if journal.header is None:
        records.write(header)
        if not args.no_session_file:
            folder = args.records.parent
            write_config_copy(folder / "layout.toml", args.layout or default_layout_path(), None)
            write_session_json(
                folder,
                {
                    "session": header["session"],
                    "records": args.records.name,
                    "participant": args.participant,
                    "condition": args.condition,
                },
            )
    elif start_at > 0:
        log.info(
            "resuming session %s at trial %d of %d%s",
            header["session"],
            start_at,
            task.trials_total,
            f" (trial {retry} was interrupted: run again)" if retry is not None else "",
        )
    try:
        return _serve(args, cfg, task, actors, records, journal)
    finally:
        records.close()


def _serve(
    args: argparse.Namespace, cfg: Any, task: Task, actors: tuple[str, str], records: jr.Writer, journal: jr.Journal
) -> int:
    node = Node(args, "task", "table")
    table = args.table
    hands: dict[str, tuple[float, float, float]] = {}
    seen_at: dict[str, float] = {}
    control = Control()

    def on_hand(actor: str):
        def cb(key: str, msg: Any) -> None:
            p = msg.p
            hands[actor] = (p[0], p[1], p[2])
            seen_at[actor] = time.monotonic()

        return cb

    node.subscribe(c.Kind.HAND_ACTUAL, c.hand_actual_key(table, actors[0]), on_hand(actors[0]))
    node.subscribe(c.Kind.TRACKER_HAND, c.tracker_hand_key(table, actors[1]), on_hand(actors[1]))
    node.subscribe(c.Kind.TASK_CONTROL, c.task_control_key(table), control.on_message)
    state_out = node.outbox(c.Kind.TASK_STATE, c.task_state_key(table))
    events_out = node.outbox(c.Kind.TASK_EVENTS, c.task_events_key(table))
    layout_msg = {"layout": dataclasses.asdict(cfg.layout), "protocol": dataclasses.asdict(cfg.protocol)}
    layout_box = Outbox(c.Kind.TASK_LAYOUT)
    queryable = node.session.declare_queryable(
        c.task_layout_key(table), lambda q: q.reply(q.key_expr, layout_box.encode(**layout_msg))
    )

    period = 1.0 / args.rate
    next_t = next_state = time.monotonic()
    waiting_logged = 0.0
    started = False
    end_reason = "completed"
    node.log.info("task on table %r: %d trials, actors %s", table, task.trials_total, actors)
    try:
        while not node.stopping.is_set():
            now = time.monotonic()
            fresh = {a: hands[a] for a in actors if a in hands and now - seen_at[a] <= args.stale}
            for kind, by, note in control.take_acks():
                events_out.send(kind=kind, trial=task.trial, actor=by)
                node.log.info("%s by %s%s", kind, by, f": {note}" if note else "")
            between = task.phase == "idle"  # no trial running: commands take effect now
            events: list[Any] = []
            if between and control.aborted:
                node.log.info("session aborted after %d trials", task.trial + 1)
                end_reason = "aborted"
                events = task.abort(now)
            elif not started:
                if len(fresh) == len(actors):
                    started = True
                    node.log.info("all actors present: session starts")
                elif now - waiting_logged > 5.0:
                    waiting_logged = now
                    node.log.info("waiting for hands of %s", [a for a in actors if a not in fresh])
            if started and not task.done and not (between and control.paused):
                events = task.step(now, fresh)
            for ev in events:
                body: dict[str, Any] = {"kind": ev.kind, "trial": ev.trial, "actor": ev.actor}
                if ev.kind in ("pick", "pass", "complete", "trial_start"):
                    body["p"] = [ev.x, ev.y, 0.0]
                if ev.kind == "trial_start":
                    # Journalled before anyone can act, so a crash during it marks a retry.
                    task.records[-1].t_start_utc = jr.utc_now()
                    records.write({"record": "start", "trial": ev.trial, "t_utc": task.records[-1].t_start_utc})
                events_out.send(**body)
                if ev.kind in ("complete", "abandon"):
                    task.records[-1].t_end_utc = jr.utc_now()
                    records.write(record_to_json(task.records[-1]))
            if events or now >= next_state:
                next_state = now + STATE_PERIOD_S
                state_out.send(**state_fields(task, fresh))
            node.publish_status(now)
            if task.done:
                if journal.end is None:
                    records.write(
                        {
                            "record": "end",
                            "reason": end_reason,
                            "trials_recorded": len(journal.recorded | {r.trial for r in task.records}),
                            "trials_completed": task.trials_completed,
                            "t_utc": jr.utc_now(),
                        }
                    )
                node.log.info(
                    "session over (%s): %d of %d trials completed", end_reason, task.trials_completed, task.trials_total
                )
                time.sleep(0.3)  # let the last state and events reach the peers
                return 0
            next_t += period
            if next_t < now - 10 * period:  # fell far behind (suspended): do not burst
                next_t = now
            node.sleep_until(next_t)
        return 0  # stopped by SIGINT/SIGTERM: a clean stop
    finally:
        queryable.undeclare()
        node.close()
