"""Replay a recorded session through the motion bridge, offline, one trial at a time.

A recording (``papac record``, ``papac demo --record``) holds what the agent asked for
(``agent/<id>/setpoint``), where the person's hand was (``tracker/<actor>/hand``), what
the bridge commanded (``bridge/<id>/command``) and the task's events and state.  For each
completed trial this feeds the recorded setpoints and hand samples, at the times they
were recorded, to a :class:`BridgeCore` driving a fresh simulated arm, one control period
a step, in this process, and compares the replayed command with the recorded one.

Open loop: the setpoints are the ones the agent sent to the recorded arm, so a change
to the bridge shows how it tracks those setpoints, not how the agent would then have
moved.  Each trial starts from the first recorded command at rest (slower than
``REST_SPEED``) from ``LEAD_IN_S`` before it, with the arm seated there by its IK.
"""

from __future__ import annotations

import argparse
import bisect
import dataclasses
import json
import math
import statistics
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

from bridges.motion.bridge import BridgeCore
from bridges.motion.config import MotionConfig
from bridges.motion.drivers.base import JointDriver
from bridges.motion.vec import Vec3
from papac_net.wire import contract as c

REST_SPEED = 0.02
"""A recorded command slower than this (m/s) is taken as at rest: a trial's replay starts there."""

LEAD_IN_S = 1.0
"""A trial's replay starts at the first recorded command at rest from this long (s) before
the trial's start (from its start, after a change of sides), and no later than the
agent's first pick."""

ON_TABLE_M = 1e-3
"""A setpoint at most this high (m) is on the table: the agent slides the disc, not lifting to release it."""

Sample = tuple[float, Vec3, Vec3]  # (t s, p m, vel m/s)


@dataclass
class Session:
    """One recording's streams for one agent, by recorded time (s, the recorder's clock)."""

    setpoints: list[Sample]
    commands: list[Sample]
    human: list[tuple[float, Vec3, Vec3 | None]]
    events: list[tuple[float, str, int, str | None]]  # (t, kind, trial, actor)
    sides: dict[int, str]  # trial -> the agent's side

    @cached_property
    def setpoint_t(self) -> list[float]:
        """The setpoints' times (s), for bisecting."""
        return [x[0] for x in self.setpoints]

    @cached_property
    def command_t(self) -> list[float]:
        """The commands' times (s), for bisecting."""
        return [x[0] for x in self.commands]

    @cached_property
    def human_t(self) -> list[float]:
        """The hand samples' times (s), for bisecting."""
        return [x[0] for x in self.human]


@dataclass(frozen=True)
class TrialReplay:
    """One trial replayed: figures for the replayed command and, ``recorded_...``, the recorded one.

    ``deviation_*_m``: distance between the replayed and the recorded tool point at the
    recorded commands' times; ``held_height_*_m``: the tool's median and highest z while
    the agent held the disc with its setpoint on the table (m; NaN, printed as null, when
    it held none);
    ``lowest_z_m``: the lowest commanded z; the bridge's protective stops and workspace
    brakes in the replay (after the starting stop's release)."""

    trial: int
    side: str
    start_s: float
    seconds: float
    deviation_p50_m: float
    deviation_max_m: float
    held_height_p50_m: float
    held_height_max_m: float
    recorded_held_height_p50_m: float
    recorded_held_height_max_m: float
    lowest_z_m: float
    recorded_lowest_z_m: float
    protective_stops: int
    workspace_brakes: int


def _vec(x: Any) -> Vec3:
    return (float(x[0]), float(x[1]), float(x[2]))


def load(path: Path | str, agent: str = "papac", actor: str = "human") -> Session:
    """The streams of ``agent`` (its setpoints and its bridge's commands), ``actor``'s hand and the
    task's events and sides from a recording; a message that does not decode is skipped."""
    from papac_net.record.reader import read

    s = Session([], [], [], [], {})
    kinds = (c.Kind.AGENT_SETPOINT, c.Kind.BRIDGE_COMMAND, c.Kind.TRACKER_HAND, c.Kind.TASK_EVENTS, c.Kind.TASK_STATE)
    for t_ns, kind, params, x in read(path).decoded(kinds):
        t = t_ns / 1e9
        if kind is c.Kind.AGENT_SETPOINT and params["id"] == agent:
            s.setpoints.append((t, _vec(x.p), _vec(x.vel)))
        elif kind is c.Kind.BRIDGE_COMMAND and params["id"] == agent:
            s.commands.append((t, _vec(x.p), _vec(x.vel)))
        elif kind is c.Kind.TRACKER_HAND and params["actor"] == actor:
            vel = getattr(x, "vel", None)  # optional: without it the bridge estimates one
            s.human.append((t, _vec(x.p), None if vel is None else _vec(vel)))
        elif kind is c.Kind.TASK_EVENTS:
            s.events.append((t, str(x.kind), int(x.trial), x.actor))
        elif kind is c.Kind.TASK_STATE:
            side = (x.sides or {}).get(agent)
            if side is not None and x.trial >= 0:
                s.sides.setdefault(int(x.trial), str(side))
    for stream in (s.setpoints, s.commands, s.human, s.events):
        stream.sort(key=lambda e: e[0])
    return s


def _holds(session: Session, trial: int, agent: str) -> list[tuple[float, float]]:
    """(from, to) s of each stretch in which ``agent`` held the disc in ``trial``."""
    out, since = [], None
    for t, kind, tr, who in session.events:
        if tr != trial:
            continue
        if kind == "pick":
            if who == agent:
                since = t
            elif since is not None:
                out.append((since, t))
                since = None
        elif kind in ("pass", "complete", "abandon") and since is not None:
            out.append((since, t))
            since = None
    return out


def _trials(session: Session) -> list[tuple[int, float, float]]:
    """(trial, start s, end s) of every completed trial."""
    starts = {tr: t for t, kind, tr, _ in session.events if kind == "trial_start"}
    return [(tr, starts[tr], t) for t, kind, tr, _ in session.events if kind == "complete" and tr in starts]


def replay_trial(
    session: Session,
    trial: int,
    make_arm: Callable[[str, Vec3], JointDriver],
    cfg: MotionConfig | None = None,
    agent: str = "papac",
) -> TrialReplay | None:
    """Replay ``trial`` (None if the recording has no start for it: no command at rest before
    the agent's first pick, or no side for the agent).  ``make_arm(side, start)``: a started
    joint-space driver seated with its tool at ``start`` (m); ``cfg``: the bridge's
    configuration (default: the shipped one)."""
    cfg = MotionConfig() if cfg is None else cfg
    span = next(((a, b) for tr, a, b in _trials(session) if tr == trial), None)
    side = session.sides.get(trial)
    if span is None or side is None:
        return None
    t_start, t_end = span
    holds = _holds(session, trial, agent)
    first = holds[0][0] if holds else t_end
    cmd_t = session.command_t
    # After a change of sides the bridge re-mounts the arm at the trial's start.
    lead_in = LEAD_IN_S if session.sides.get(trial - 1, side) == side else 0.0
    i = bisect.bisect_left(cmd_t, t_start - lead_in)
    while i < len(cmd_t) and cmd_t[i] <= first and math.hypot(*session.commands[i][2]) > REST_SPEED:
        i += 1
    if i >= len(cmd_t) or cmd_t[i] > first:
        return None
    t0 = cmd_t[i]
    arm = make_arm(side, session.commands[i][1])
    core = BridgeCore(cfg.limits, cfg.separation, cfg.bridge, arm.actual(), arm=arm)
    dt = core.dt
    sp, hum = session.setpoints, session.human
    k = bisect.bisect_left(session.setpoint_t, t0)
    h = bisect.bisect_left(session.human_t, t0 - 0.5)
    steps: list[tuple[float, tuple[float, float, float]]] = []
    held_z, sp_z = [], 0.0
    # The core starts in a protective stop, released after resume_hold_s of clear
    # separation: it runs that long first, the arm at rest, as the recorded bridge had.
    t, hold_i = t0 - cfg.separation.resume_hold_s - 0.05, 0
    while t <= t_end:
        while k < len(sp) and sp[k][0] <= t and t >= t0:
            core.offer_setpoint(sp[k][0], sp[k][1], sp[k][2])
            sp_z = sp[k][1][2]
            k += 1
        while h < len(hum) and hum[h][0] <= t:
            core.offer_human(hum[h][0], hum[h][1], hum[h][2])
            h += 1
        cmd = core.step(t, arm.actual())
        arm.command_joints(*cmd.joints)
        if t >= t0:
            steps.append((t, cmd.p))
        while hold_i < len(holds) and t > holds[hold_i][1]:
            hold_i += 1
        if hold_i < len(holds) and holds[hold_i][0] <= t and sp_z <= ON_TABLE_M:
            held_z.append(cmd.p[2])
        t += dt
    rec = session.commands[i : bisect.bisect_right(cmd_t, t_end)]
    step_t = [x[0] for x in steps]
    dev = sorted(math.dist(p, steps[min(bisect.bisect_left(step_t, tr), len(steps) - 1)][1]) for tr, p, _ in rec)
    rec_held = _recorded_held(session, holds, t0)
    return TrialReplay(
        trial=trial,
        side=side,
        start_s=t0 - t_start,
        seconds=t_end - t0,
        deviation_p50_m=dev[len(dev) // 2] if dev else math.nan,
        deviation_max_m=dev[-1] if dev else math.nan,
        held_height_p50_m=_median(held_z),
        held_height_max_m=max(held_z, default=math.nan),
        recorded_held_height_p50_m=_median(rec_held),
        recorded_held_height_max_m=max(rec_held, default=math.nan),
        lowest_z_m=min(p[2] for _, p in steps),
        recorded_lowest_z_m=min((p[2] for _, p, _ in rec), default=math.nan),
        protective_stops=core.counters["protective_stops"],
        workspace_brakes=core.counters["workspace_brakes"],
    )


def _median(xs: list[float]) -> float:
    return statistics.median(xs) if xs else math.nan


def _recorded_held(session: Session, holds: Sequence[tuple[float, float]], t0: float) -> list[float]:
    """The recorded command's z (m) while held with the setpoint on the table, as in the replay."""
    sp_t, cmd_t = session.setpoint_t, session.command_t
    out = []
    for a, b in holds:
        for t, p, _ in session.commands[bisect.bisect_left(cmd_t, max(a, t0)) : bisect.bisect_right(cmd_t, b)]:
            j = bisect.bisect_right(sp_t, t) - 1
            if j >= 0 and session.setpoints[j][1][2] <= ON_TABLE_M:
                out.append(p[2])
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Replay a recording's trials through the bridge and a simulated arm; one JSON line a trial, then totals."""
    from bridges.motion.drivers.base import DriverError
    from bridges.motion.node import make_driver
    from papac_net.argtypes import identifier, input_file
    from papac_net.config import ConfigError, load_toml
    from papac_net.sim import jsonable

    p = argparse.ArgumentParser(prog="python -m bridges.motion.replay", description=main.__doc__)
    p.add_argument("recording", type=input_file, help="an MCAP file from papac record or papac demo --record")
    p.add_argument("--arm", type=identifier, default="ur5e", help="the simulated arm the session ran (ur5e, panda)")
    p.add_argument("--config", type=input_file, default=None, help="motion TOML for the replayed bridge")
    p.add_argument("--trial", type=int, action="append", default=None, help="replay only this trial (repeatable)")
    p.add_argument("--id", type=identifier, default="papac", help="the agent whose bridge is replayed")
    p.add_argument("--actor", type=identifier, default="human", help="the person whose hand the bridge keeps from")
    args = p.parse_args(argv)
    try:
        cfg = load_toml(MotionConfig, args.config)
    except ConfigError as e:
        print(f"error: --config: {e}", file=sys.stderr)
        return 2
    session = load(args.recording, args.id, args.actor)
    if not session.setpoints or not session.commands:
        print(f"error: {args.recording}: no setpoints or bridge commands of {args.id!r} in it", file=sys.stderr)
        return 2
    options = {"arm": args.arm}

    def make_arm(side: str, start: Vec3) -> Any:
        arm = make_driver("sim-arm", side, start, 1.0 / cfg.bridge.rate_hz, options)
        arm.start()
        return arm

    try:  # a bad --arm ends here, by name
        make_arm("A", (0.3, 0.15, 0.0)).stop()
    except (ValueError, OSError, DriverError) as e:
        print(f"error: --arm {args.arm}: {e}", file=sys.stderr)
        return 2

    wanted = set(args.trial) if args.trial else None
    done: list[TrialReplay] = []
    for trial, _a, _b in _trials(session):
        if wanted is not None and trial not in wanted:
            continue
        r = replay_trial(session, trial, make_arm, cfg, args.id)
        if r is not None:
            done.append(r)
            print(json.dumps(jsonable(dataclasses.asdict(r))), flush=True)
    if not done:
        why = "none completed with the agent at rest before its first pick"
        print(f"error: no trial could be replayed ({why})", file=sys.stderr)
        return 1
    heights = [r.held_height_max_m for r in done if not math.isnan(r.held_height_max_m)]
    print(
        json.dumps(
            jsonable(
                {
                    "trials": len(done),
                    "deviation_p50_m": sorted(r.deviation_p50_m for r in done)[len(done) // 2],
                    "deviation_max_m": max(r.deviation_max_m for r in done),
                    "held_height_max_m": max(heights) if heights else math.nan,
                    "lowest_z_m": min(r.lowest_z_m for r in done),
                    "protective_stops": sum(r.protective_stops for r in done),
                    "workspace_brakes": sum(r.workspace_brakes for r in done),
                }
            )
        )
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
