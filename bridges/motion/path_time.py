"""The fastest an arm can drive a tool path: a lower bound on a run's movement times.

Given the path an arm's tool point took (m, table frame), ``path_time`` maps it through the
driver's IK to a joint path and finds the time-optimal way along it within the arm's
normal joint velocity and acceleration limits (``JointLimits.max_velocity``,
``max_acceleration``), leaving and arriving at the speeds the recorded motion had there:
TOPP-RA, the reachability-analysis form of time-optimal path parameterisation (the
``toppra`` package).  Jerk is not limited, so no trajectory the bridge commands (ruckig,
jerk-limited, within the same limits) drives that joint path faster: the figure is a
lower bound, and measured minus bound is what the loop's tracking costs on top of the
arm's own physics.  For an arm with more joints than the tool-down task needs (the
Panda's seven), the IK's resolution of the redundancy picks the joint path, which the
bridge's joint command need not follow exactly: there the bound is the IK path's.

``movement_bounds`` applies it to a run's trial records: every stretch in which the
agent's hand moved the task on (its reach for the disc, its carry to the target or to a
pass), measured and bounded, and the trial times with each such stretch at its bound.
The demo's JSON summary prints the figures for a joint-space arm (``bridges.motion.watch``;
docs/fidelity.md has them); for a run folder already written::

    python -m bridges.motion.path_time RUN_DIR [--arm panda]

Units: s, m, rad.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import toppra
import toppra.algorithm
import toppra.constraint

from bridges.motion.drivers.base import JointDriver
from papac_net import plugins
from papac_net.task import load_task_config
from papac_net.task.record import TrialRecord

STEP_M = 0.02
"""Spacing (m) the tool path is resampled at before the IK.  The recorded path carries the
command's millimetre wiggles, whose second differences would be read as joint
accelerations; over 1-2 cm the bound moves by under 0.1 s (docs/fidelity.md)."""

GRID_M = 0.01
"""Spacing (rad, along the joint path's arc length) of TOPP-RA's grid."""

JUMP_RAD = 1.0
"""A joint moving more than this (rad) between two points ``STEP_M`` apart is a jump of the
IK (a turn of the pan at its range's end, a wrist flip), not a path the arm can drive:
such a path gets no bound rather than a wrong one."""


def resample(points: Sequence[Sequence[float]], step_m: float = STEP_M) -> np.ndarray:
    """The path through ``points`` (N x 3, m) at ``step_m`` spacing along its length, ends kept."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    d = np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))))
    if d[-1] <= 0.0:
        return p[:1]
    s = np.arange(0.0, d[-1], step_m)
    if d[-1] - s[-1] > 0.5 * step_m:
        s = np.append(s, d[-1])
    else:
        s[-1] = d[-1]
    return np.stack([np.interp(s, d, p[:, k]) for k in range(3)], axis=1)


def joint_path(arm: JointDriver, points: np.ndarray, near_q: Sequence[float] | None = None) -> np.ndarray:
    """IK of each point (rad, N x dof), each continuous with the one before; the first
    continuous with ``near_q`` (default: the arm's measured joints)."""
    near = tuple(arm.joints() if near_q is None else near_q)
    out = []
    for p in points:
        near = arm.ik(tuple(float(x) for x in p), near)
        out.append(near)
    return np.asarray(out, dtype=float)


def fastest_time(
    q: np.ndarray,
    max_velocity: Sequence[float],
    max_acceleration: Sequence[float],
    speeds: tuple[float, float] = (0.0, 0.0),
) -> float:
    """The least time (s) to drive the joint path ``q`` (N x dof, rad) within the per-joint
    velocity (rad/s) and acceleration (rad/s^2) limits, leaving its start and arriving at
    its end at ``speeds`` along it (rad/s of joint-space arc length; at rest by default).
    Speeds the limits cannot take there are lowered until they can.  0 for a path that
    does not move, NaN when TOPP-RA finds no parameterisation at all."""
    q = np.asarray(q, dtype=float)
    s = np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(q, axis=0), axis=1))))
    keep = np.concatenate(([True], np.diff(s) > 1e-9))
    s, q = s[keep], q[keep]
    if len(s) < 2:
        return 0.0
    if len(s) == 2:  # a spline needs three knots: put one halfway
        s, q = np.array([s[0], 0.5 * s[1], s[1]]), np.stack([q[0], 0.5 * (q[0] + q[1]), q[1]])
    v = np.asarray(max_velocity, dtype=float)
    a = np.asarray(max_acceleration, dtype=float)
    path = toppra.SplineInterpolator(s, q)
    constraints = [
        toppra.constraint.JointVelocityConstraint(np.stack([-v, v], axis=1)),
        toppra.constraint.JointAccelerationConstraint(np.stack([-a, a], axis=1)),
    ]
    grid = np.linspace(0.0, s[-1], max(100, math.ceil(s[-1] / GRID_M) + 1))
    algo = toppra.algorithm.TOPPRA(constraints, path, gridpoints=grid, parametrizer="ParametrizeConstAccel")
    sd0, sd1 = speeds
    for _ in range(8):
        traj = algo.compute_trajectory(sd0, sd1)
        if traj is not None:
            return float(traj.duration)
        sd0, sd1 = 0.5 * sd0, 0.5 * sd1
    traj = algo.compute_trajectory(0.0, 0.0)
    return math.nan if traj is None else float(traj.duration)


def path_time(
    arm: JointDriver,
    points: Sequence[Sequence[float]],
    near_q: Sequence[float] | None = None,
    step_m: float = STEP_M,
    speeds: tuple[float, float] = (0.0, 0.0),
) -> tuple[float, tuple[float, ...]]:
    """The least time (s) ``arm`` needs to drive its tool point along ``points`` (m, table
    frame) within its normal joint limits (jerk unlimited), leaving and arriving at the
    tool speeds ``speeds`` (m/s; at rest by default), and the joints (rad) at the path's
    end.  The joint path starts continuous with ``near_q`` (default: the arm's measured
    joints); NaN when the IK jumps (``JUMP_RAD``)."""
    p = resample(points, step_m)
    q = joint_path(arm, p, near_q)
    end = tuple(float(x) for x in q[-1])
    if len(q) > 1 and float(np.abs(np.diff(q, axis=0)).max()) > JUMP_RAD:
        return math.nan, end
    sd = (0.0, 0.0)
    if len(q) > 1:  # tool speed to joint-path speed over the first and the last step

        def rate(i: int, j: int) -> float:
            return float(np.linalg.norm(q[i] - q[j]) / max(float(np.linalg.norm(p[i] - p[j])), 1e-12))

        sd = (speeds[0] * rate(1, 0), speeds[1] * rate(-1, -2))
    jl = arm.joint_limits
    return fastest_time(q, jl.max_velocity, jl.max_acceleration, sd), end


def end_speeds(samples: Sequence[Sequence[float]], span_s: float = 0.02) -> tuple[float, float]:
    """A timed path's speed (m/s) over its first and its last ``span_s`` seconds:
    ``samples`` are (t s, x, y, z m) in time order."""
    if len(samples) < 2:
        return 0.0, 0.0

    def speed(a: Sequence[float], b: Sequence[float]) -> float:
        dt = abs(b[0] - a[0])
        return math.dist(a[1:4], b[1:4]) / dt if dt > 0.0 else 0.0

    t0, t1 = samples[0][0], samples[-1][0]
    first = next((x for x in samples if x[0] - t0 >= span_s), samples[-1])
    last = next((x for x in reversed(samples) if t1 - x[0] >= span_s), samples[0])
    return speed(samples[0], first), speed(last, samples[-1])


@dataclass(frozen=True, slots=True)
class Movement:
    """A stretch of a trial in which the actor's hand moved the task on (s, task clock).

    ``kind``: "reach" (to a pick: the disc on the table, or one passed to it) or "carry"
    (from its pick to its pass or to the target)."""

    kind: str
    t0: float
    t1: float


def movements(rec: TrialRecord, actor: str) -> list[Movement]:
    """The stretches of a completed trial in which ``actor`` moved the task on.

    The trial's events in time order: the disc appears, someone picks it, the holder
    passes (the other picks it up), ... until the target is reached.  ``actor`` reaches
    from the event before each of its picks (the start, or the other's pass) and carries
    from its pick to its next pass or to the end."""
    if not rec.completed or rec.t_end is None:
        return []
    events = sorted([(t, "pick", who) for t, who in rec.picks] + [(t, "pass", who) for t, who, _x, _y in rec.passes])
    out: list[Movement] = []
    last = rec.t_start
    holding = False
    for t, what, who in events:
        if what == "pick" and who == actor:
            out.append(Movement("reach", last, t))
            holding = True
        elif what == "pass" and who == actor and holding:
            out.append(Movement("carry", last, t))
            holding = False
        last = t
    if holding:
        out.append(Movement("carry", last, rec.t_end))
    return out


def _samples(rec: TrialRecord, actor: str, m: Movement) -> list[tuple[float, float, float, float]]:
    return [tuple(x) for x in rec.paths.get(actor, []) if m.t0 <= x[0] <= m.t1]  # type: ignore[misc]


def movement_bounds(
    records: Iterable[TrialRecord], arms: Mapping[str, JointDriver], actor: str = "papac"
) -> dict[str, object]:
    """The run's movement times against the arm's bound (s; NaN where there is none).

    ``arms``: a driver for each side ("A", "B") the actor sat at, for its kinematics and
    limits.  Figures: ``agent_reach_bound_s`` and ``agent_carry_bound_s``, over the same
    trials as the summary's ``agent_reach_s`` and ``agent_carry_s`` (the actor picked first
    and placed without a pass); ``trial_time_bound_mean_s``, the mean trial time with
    every stretch the actor moved the task on at its bound (the others as measured);
    ``movements_bounded`` and ``movements_unbounded`` (TOPP-RA found no parameterisation);
    ``movement_time_s`` and ``movement_bound_s``, totals over every bounded stretch;
    ``movement_bound_ratio_max``, the largest bound / measured of a stretch, and
    ``movements_over_bound``, the stretches whose bound is above the time they took.
    The arm drove each within the limits the bound assumes, and with jerk limited, so a
    stretch over its bound is the resampling's miss, not the arm's: a short stretch that
    hooks and lifts within a few centimetres (a pass released near the base) reads as
    more curved at ``STEP_M`` than the command was."""
    reach, carry, trials = [], [], []
    measured_total = bound_total = 0.0
    closest = math.nan
    bounded = unbounded = over = 0
    for rec in records:
        if rec.practice or not rec.completed or rec.t_end is None:
            continue
        arm = arms.get(rec.sides.get(actor, ""))
        saved = 0.0
        plain = rec.first_picker == actor and not rec.passes
        near = None  # each movement's joint path goes on from the one before
        for m in movements(rec, actor) if arm is not None else []:
            samples = _samples(rec, actor, m)
            b = math.nan
            if len(samples) >= 2:
                pts = [x[1:4] for x in samples]
                b, near = path_time(arm, pts, near, speeds=end_speeds(samples))
            if math.isnan(b):
                unbounded += 1
                continue
            bounded += 1
            over += b > m.t1 - m.t0
            closest = b / (m.t1 - m.t0) if math.isnan(closest) else max(closest, b / (m.t1 - m.t0))
            measured_total += m.t1 - m.t0
            bound_total += b
            saved += (m.t1 - m.t0) - b
            if plain:
                (reach if m.kind == "reach" else carry).append(b)
        trials.append(rec.t_end - rec.t_start - saved)

    def mean(xs: list[float]) -> float:
        return statistics.fmean(xs) if xs else math.nan

    return {
        "agent_reach_bound_s": mean(reach),
        "agent_carry_bound_s": mean(carry),
        "trial_time_bound_mean_s": mean(trials),
        "movements_bounded": bounded,
        "movements_unbounded": unbounded,
        "movements_over_bound": over,
        "movement_time_s": measured_total,
        "movement_bound_s": bound_total,
        "movement_bound_ratio_max": closest,
    }


def run_arms(run_dir: Path, stats: Mapping[str, object]) -> dict[str, JointDriver]:
    """The run's driver, as the bridge's stats name it (``driver``, ``driver_options``,
    ``period_s``), built anew and not started for each side; {} unless it is a joint-space
    arm.  A driver connects only in ``start`` (drivers/base.py), so building one moves nothing."""
    name = stats.get("driver")
    if not isinstance(name, str):
        return {}
    layout_path = run_dir / "layout.toml"
    layout = load_task_config(layout_path if layout_path.exists() else None).layout
    make = plugins.load("papac.drivers", name)
    options = stats.get("driver_options")
    period = stats.get("period_s")
    arms = {}
    for side in ("A", "B"):
        start = (*layout.side(side).rest_centre, 0.0)
        arm = make(side, start, float(period) if isinstance(period, (int, float)) else 0.001,
                   dict(options) if isinstance(options, dict) else {})  # fmt: skip
        if not isinstance(arm, JointDriver):
            return {}
        arms[side] = arm
    return arms


def main(argv: Sequence[str] | None = None) -> int:
    """Print a run folder's bound figures (``movement_bounds``) as one JSON line."""
    from papac_net.nodes.task_node import read_trials  # a node module: only for this command

    p = argparse.ArgumentParser(prog="python -m bridges.motion.path_time", description=main.__doc__)
    p.add_argument("run", type=Path, help="a run folder (papac demo --out)")
    p.add_argument("--arm", default=None, help="the sim-arm driver's arm, for a run whose bridge stats do not name it")
    p.add_argument("--actor", default="papac", help="whose movements (default: papac)")
    args = p.parse_args(argv)
    if not (args.run / "trials.jsonl").is_file():
        raise SystemExit(f"error: {args.run}: no trials.jsonl (expected a run folder, papac demo --out)")
    stats_path = args.run / "bridge-stats.json"
    stats = json.loads(stats_path.read_text()) if stats_path.exists() else {}
    if "driver" not in stats or args.arm is not None:
        stats = {**stats, "driver": "sim-arm", "driver_options": {"arm": args.arm or "ur5e"}}
    arms = run_arms(args.run, stats)
    if not arms:
        raise SystemExit(f"error: {args.run}: the run's driver {stats['driver']!r} is not a joint-space arm")
    figures = movement_bounds(read_trials(args.run / "trials.jsonl"), arms, args.actor)
    print(json.dumps({k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in figures.items()}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
