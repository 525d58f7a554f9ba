"""The closed loop in one process, no network: PAPAc and a partner at one table.

This is the shell around the pure core for ``papac sim``: it steps the task and both
hands with the model's fixed step, turns the task state into each hand's perception and
collects trial records and sub-movements.  :func:`summarise` computes the figures the
paper reports.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

from papac_net.model import Disc, HandAgent, ModelParams, Perception, Seat, SimulatedHuman, SubMovement
from papac_net.task import Task, TaskConfig, TrialRecord

AGENT, PARTNER = "papac", "partner"

# The paper's table (Results): measure -> (human-human mean, SD, PAPAc-human mean, SD).
PAPER = {
    "pick_share": (0.46, 0.23, 0.47, 0.06),
    "pass_rate": (0.14, 0.17, 0.14, 0.02),
    "trial_time_s": (2.91, 0.83, 2.95, 0.20),
}

# Sub-movements shorter than this are corrections, not movements; left out of the figures.
MIN_CHORD_M = 0.05
MIN_DURATION_S = 0.1


@dataclass
class SimResult:
    """Everything a session leaves: trial records and each hand's sub-movements."""

    seed: int
    trials_requested: int
    pair: str  # "<agent seat model>-<partner model>", e.g. "papac-human"
    records: list[TrialRecord]
    submovements: dict[str, list[SubMovement]] = field(default_factory=dict)
    sim_time_s: float = 0.0
    actors: tuple[str, str] = (AGENT, PARTNER)  # (agent seat, partner) names in the records


def fill_perception(
    per: Perception, me: str, task: TaskLike, co: tuple[float, float, float, float] | None, present: bool = True
) -> None:
    """Turn the task state into what ``me`` perceives.

    ``task`` is a :class:`~papac_net.task.Task` or anything with its state attributes
    (the agent node's view of ``task/state``); ``co`` is the co-actor's hand (x, y, vx,
    vy) in m and m/s, or None when unknown (a stale tracker).
    """
    phase = task.phase
    if phase == "free":
        per.disc = Disc.FREE
    elif phase == "held":
        per.disc = Disc.MINE if task.holder == me else Disc.THEIRS
    else:
        per.disc = Disc.ABSENT
    per.disc_x, per.disc_y = task.disc_x, task.disc_y
    per.passed_by_me = task.passed_by == me
    per.passed_to_take = task.passed_by is not None and task.passed_by != me
    per.passed_to_me = task.received and task.holder == me
    per.target_x, per.target_y = task.target_x, task.target_y
    per.coactor_present = present
    per.coactor_known = present and co is not None
    if co is not None:
        per.co_x, per.co_y, per.co_vx, per.co_vy = co


class TaskLike(Protocol):
    phase: str
    disc_x: float
    disc_y: float
    holder: str | None
    passed_by: str | None
    received: bool
    target_x: float
    target_y: float


def hand_of(h: HandAgent) -> tuple[float, float, float, float]:
    """A hand model's (x, y, vx, vy), as another hand perceives it (m, m/s)."""
    return (h.x, h.y, h.vx, h.vy)


def seat_for(task: Task, actor: str) -> Seat:
    side = task.sides[actor]
    sl = task.layout.side(side)
    return Seat(side, sl.rest_centre, sl.rest_size)


def make_hand(model: str, params: ModelParams, seed: int) -> HandAgent:
    """A hand driven by ``model``: ``"papac"`` or ``"human"`` (the simulated co-actor)."""
    if model == "human":
        return SimulatedHuman(params.human, dt=params.dt, seed=seed, record_submovements=True)
    if model == "papac":
        return HandAgent(params.agent, dt=params.dt, seed=seed, record_submovements=True)
    raise ValueError(f"unknown model {model!r} (human or papac)")


def run_sim(
    params: ModelParams,
    task_cfg: TaskConfig,
    trials: int | None = None,
    seed: int = 0,
    partner: str = "human",
    progress: Callable[[int], None] | None = None,
    path_dt: float = 0.01,
    agent_model: str = "papac",
) -> SimResult:
    """Run one session; ``progress`` is called with the number of trials ended so far.

    The first seat is PAPAc's (``agent_model="human"`` puts a second simulated human
    there, for the human-human comparison); ``partner`` is who sits opposite.
    """
    agent = make_hand(agent_model, params, seed * 3 + 1)
    other = make_hand(partner, params, seed * 3 + 2)
    dt = params.dt
    task = Task(task_cfg.layout, task_cfg.protocol, (AGENT, PARTNER), trials=trials, seed=seed * 3, path_dt=path_dt)
    per_a, per_o = Perception(), Perception()
    hands = {AGENT: agent.position, PARTNER: other.position}
    t, ended = 0.0, 0
    step_count = 0
    a_step, o_step, t_step = agent.step, other.step, task.step  # bound once: the loop runs ~10^6 times
    while not task.done:
        hands[AGENT] = (agent.x, agent.y, agent.z)
        hands[PARTNER] = (other.x, other.y, other.z)
        events = t_step(t, hands)
        if events:
            for ev in events:
                if ev.kind == "block_start":
                    agent.seat(seat_for(task, AGENT), place_at_rest=True)
                    other.seat(seat_for(task, PARTNER), place_at_rest=True)
                elif ev.kind == "trial_start":
                    agent.new_trial()
                    other.new_trial()
                elif ev.kind in ("complete", "abandon"):
                    ended += 1
                    if progress is not None:
                        progress(ended)
        fill_perception(per_a, AGENT, task, hand_of(other))
        fill_perception(per_o, PARTNER, task, hand_of(agent))
        a_step(per_a)
        o_step(per_o)
        step_count += 1
        t = step_count * dt  # no accumulated rounding over a 20-minute session
    agent.finish()
    other.finish()
    return SimResult(
        seed,
        task.trials_total,
        f"{agent_model}-{partner}",
        task.records,
        {AGENT: agent.submovements, PARTNER: other.submovements},
        t,
    )


def _movements(subs: list[SubMovement]) -> list[SubMovement]:
    """Whole sub-movements: ended by reaching their sub-goal, long enough to be movements."""
    return [s for s in subs if s.achieved and s.chord >= MIN_CHORD_M and s.t_end - s.t0 >= MIN_DURATION_S]


def progress_times(
    samples: list[tuple[float, float, float, float]],
    t0: float,
    t1: float,
    fractions: tuple[float, ...] = (1 / 3, 2 / 3),
) -> list[float]:
    """When a hand first got each fraction of the way from where it was at ``t0`` to where
    it was at ``t1`` (s after t0), by straight-line distance to its end point.

    ``samples``: (t s, x, y, z m), in time order.  A hand that first moves away from its
    end point (a turn) gets there later; NaN for a fraction never reached, or no samples.
    """
    seg = [s for s in samples if t0 <= s[0] <= t1]
    if len(seg) < 2:
        return [math.nan] * len(fractions)
    end = seg[-1][1:]
    d0 = math.dist(seg[0][1:], end)
    out = []
    for f in fractions:
        left = (1.0 - f) * d0
        out.append(next((s[0] - t0 for s in seg if math.dist(s[1:], end) <= left), math.nan))
    return out


def _movement_times(done: list[TrialRecord], actor: str) -> dict[str, object]:
    """Reach (disc appears -> first pick) and carry (pick -> placed) of the trials ``actor``
    picked first and placed without a pass: means (s), and when each was a third and two
    thirds of the way (``progress_times``, means over the trials)."""
    mine = [r for r in done if r.first_picker == actor and not r.passes and r.t_first_pick is not None]

    def mean(xs: list[float]) -> float:
        xs = [x for x in xs if not math.isnan(x)]
        return statistics.fmean(xs) if xs else math.nan

    reach = [progress_times(r.paths.get(actor, []), r.t_start, r.t_first_pick) for r in mine]  # type: ignore[arg-type]
    carry = [progress_times(r.paths.get(actor, []), r.t_first_pick, r.t_end) for r in mine]  # type: ignore[arg-type]
    return {
        "reach_s": mean([r.t_first_pick - r.t_start for r in mine]),  # type: ignore[operator]
        "reach_thirds_s": [mean([x[k] for x in reach]) for k in range(2)],
        "carry_s": mean([r.t_end - r.t_first_pick for r in mine]),  # type: ignore[operator]
        "carry_thirds_s": [mean([x[k] for x in carry]) for k in range(2)],
    }


def jsonable(summary: dict[str, object]) -> dict[str, object]:
    """The figures as JSON can carry them: NaN (no such trials) as null, in lists too."""

    def fix(v: object) -> object:
        if isinstance(v, float) and math.isnan(v):
            return None
        return [fix(x) for x in v] if isinstance(v, list) else v

    return {k: fix(v) for k, v in summary.items()}


def summarise(res: SimResult) -> dict[str, object]:
    """The session's figures (the JSON summary of ``papac sim``); practice trials are
    left out."""
    recs = [r for r in res.records if not r.practice]
    agent, partner = res.actors
    done = [r for r in recs if r.completed]
    picked = [r for r in recs if r.first_picker is not None]

    def share(actor: str) -> float:
        return sum(1 for r in picked if r.first_picker == actor) / len(picked) if picked else math.nan

    def pass_rate(actor: str) -> float:
        mine = [r for r in picked if r.first_picker == actor]
        return sum(1 for r in mine if any(p[1] == actor for p in r.passes)) / len(mine) if mine else math.nan

    durations = [r.duration for r in done if r.duration is not None]
    moves = _movements(res.submovements.get(agent, []))
    early = [s for s in moves if s.t_peak - s.t0 <= 0.5 * (s.t_end - s.t0)]
    curv = [s.path_length / s.chord for s in moves if s.arrived and s.chord > 0]
    p_moves = _movements(res.submovements.get(partner, []))
    return {
        "seed": res.seed,
        "pair": res.pair,
        "trials_requested": res.trials_requested,
        "trials_completed": len(done),
        "agent_pick_share": share(agent),
        "agent_pass_rate": pass_rate(agent),
        "partner_pick_share": share(partner),
        "partner_pass_rate": pass_rate(partner),
        "trial_time_mean_s": statistics.fmean(durations) if durations else math.nan,
        "trial_time_sd_s": statistics.stdev(durations) if len(durations) > 1 else math.nan,
        "peak_speed_first_half_share": len(early) / len(moves) if moves else math.nan,
        "partner_peak_speed_first_half_share": (
            sum(1 for s in p_moves if s.t_peak - s.t0 <= 0.5 * (s.t_end - s.t0)) / len(p_moves) if p_moves else math.nan
        ),
        "initial_heading_error_mean_deg": (
            math.degrees(statistics.fmean(s.heading_error0 for s in moves)) if moves else math.nan
        ),
        "path_curvature_mean": statistics.fmean(curv) if curv else math.nan,
        **{f"agent_{k}": v for k, v in _movement_times(done, agent).items()},
        **{f"partner_{k}": v for k, v in _movement_times(done, partner).items()},
        "submovements": len(moves),
        "sim_time_s": res.sim_time_s,
    }
