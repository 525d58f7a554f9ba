"""Benchmarks that print figures (one JSON line each), never pass/fail.

- ``step``: one PAPAc step (eq 6-10 and the integrator) with the disc free and a moving
  co-actor, timed in batches; baseline: a no-op method call in the same loop shape.
- ``sim``: one whole session (default the 2 x 150 protocol) at the 1 ms step, wall time
  against simulated time.
- ``tables``: N tables of task, agent and simulated tracker through one router, latency
  and CPU per table count (:mod:`papac_net.bench_tables`).
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from papac_net.model import Disc, HandAgent, ModelParams, Perception, Seat
from papac_net.sim import run_sim
from papac_net.task import load_task_config


class _Noop:
    def step(self, per: Perception) -> None:
        pass


def _time_batches(fn, per: Perception, batches: int, batch: int) -> list[float]:
    out = []
    clock = time.perf_counter_ns
    for _ in range(batches):
        t0 = clock()
        for _ in range(batch):
            fn(per)
        out.append((clock() - t0) / batch / 1000.0)  # us per call
    return out


def bench_step(batches: int = 2000, batch: int = 100) -> dict[str, object]:
    """Median and p99 (us) of one agent step, and its ratio to a no-op call."""
    params = ModelParams()
    agent = HandAgent(params.agent, dt=params.dt, seed=1)
    agent.seat(Seat("A", (0.3, 0.15), (0.4, 0.2)), place_at_rest=True)
    agent.new_trial()
    per = Perception(
        disc=Disc.FREE,
        disc_x=-0.6,
        disc_y=0.42,
        target_x=0.6,
        target_y=0.75,
        coactor_present=True,
        coactor_known=True,
        co_x=0.3,
        co_y=0.6,
        co_vx=-0.4,
        co_vy=-0.2,
    )
    _time_batches(agent.step, per, 50, batch)  # warm-up
    steps = sorted(_time_batches(agent.step, per, batches, batch))
    base = sorted(_time_batches(_Noop().step, per, batches, batch))
    med, base_med = statistics.median(steps), statistics.median(base)
    return {
        "bench": "step",
        "unit": "us",
        "calls": batches * batch,
        "median_us": round(med, 3),
        "p99_us": round(float(np.percentile(steps, 99)), 3),
        "max_batch_us": round(steps[-1], 3),
        "baseline_noop_median_us": round(base_med, 4),
        "ratio_to_noop": round(med / base_med, 1),
        "goal_median_us": 10.0,
    }


def bench_sim(trials: int | None = None, seed: int = 0) -> dict[str, object]:
    """Wall time of one session against its simulated time, and the cost per 1 ms step."""
    params = ModelParams()
    cfg = load_task_config()
    t0 = time.perf_counter()
    res = run_sim(params, cfg, trials=trials, seed=seed)
    wall = time.perf_counter() - t0
    steps = int(round(res.sim_time_s / params.dt))
    step = bench_step(batches=500)
    per_loop = wall / steps * 1e6
    return {
        "bench": "sim",
        "trials": len(res.records),
        "dt_s": params.dt,
        "sim_time_s": round(res.sim_time_s, 1),
        "wall_s": round(wall, 2),
        "x_real_time": round(res.sim_time_s / wall, 1),
        "loop_us": round(per_loop, 2),
        "agent_step_median_us": step["median_us"],
        "ratio_loop_to_agent_step": round(per_loop / float(step["median_us"]), 2),  # type: ignore[arg-type]
        "goal_x_real_time": 100.0,
    }
