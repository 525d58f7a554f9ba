"""Without a motion bridge nothing moves: ``papac sim`` and the networked simulated human
produce, for a seed, bit for bit what they produced before the avoidance (avoid.py,
margin.py) was added.  The digests below were taken from the code before that change.

A digest covers every trial record (its row and its hand paths) and every sub-movement,
so a difference in the last bit of one hand position anywhere changes it.  They are this
platform's floating point (x86-64 Linux, CPython 3.11, numpy's PCG64): regenerate on
another with ``python tests/test_unchanged.py`` from a checkout of the older code.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bridges.tracker.sources.base import World  # noqa: E402
from bridges.tracker.sources.sim import SimHumanSource  # noqa: E402
from papac_net.model import HandAgent, ModelParams, Perception  # noqa: E402
from papac_net.sim import fill_perception, run_sim, seat_for  # noqa: E402
from papac_net.task import Task, load_task_config  # noqa: E402

SIM = {
    ("papac", "human", 0): "3f91988d9581b1dec29965e4424e2c6e8ced8c8b62e6aae744cf34a80584de35",
    ("papac", "human", 7): "4066e36ba9771f0a1554bdeb5dca38d6b7e5270a80d5e5fbee1152ee7845cd8e",
    ("human", "human", 1): "4169d380f42fe0ee1927c7fe0032100aa389799420b050bbd9d95e4c3672c451",
    ("papac", "papac", 2): "72e8da9846cd4a2a110c27803fb04a5addd58e8c70bf374031c1f98539b5559a",
}
SOURCE = "287ddef91e83d1316f670c9358b6bdf267481b3464160c30f7ebd11f12d63d7d"


def sim_digest(agent: str, partner: str, seed: int, trials: int = 20) -> str:
    """sha256 of a ``papac sim`` session's records, hand paths and sub-movements."""
    res = run_sim(ModelParams(), load_task_config(), trials=trials, seed=seed, partner=partner, agent_model=agent)
    h = hashlib.sha256()
    for r in res.records:
        h.update(json.dumps(r.row(), sort_keys=True, default=str).encode())
        h.update(json.dumps(r.paths, default=str).encode())
    for _, subs in sorted(res.submovements.items()):
        for s in subs:
            fields = (s.goal, s.t0, s.heading_error0, s.t_peak, s.v_peak, s.t_end, s.path_length, s.chord)
            h.update(repr(fields).encode())
    return h.hexdigest()


def source_digest(seed: int = 3, trials: int = 6, bridged: bool = False) -> str:
    """sha256 of the samples the ``sim`` tracker source publishes, polled every 2 ms of a
    simulated clock against an in-process task and PAPAc, as the tracker bridge polls it."""
    cfg, params = load_task_config(), ModelParams()
    task = Task(cfg.layout, cfg.protocol, ("papac", "human"), trials=trials, seed=seed)
    src = SimHumanSource("human", params, cfg.layout, seed=seed)
    agent = HandAgent(params.agent, dt=params.dt, seed=seed)
    world = World(agent_present=True, bridged=bridged)
    per, h, hx = Perception(), hashlib.sha256(), (0.3, 0.686, 0.0)
    step, t = 0, 0.0
    while not task.done and step < 200_000:
        for ev in task.step(t, {"papac": (agent.x, agent.y, agent.z), "human": hx}):
            if ev.kind == "block_start":
                agent.seat(seat_for(task, "papac"), place_at_rest=True)
            elif ev.kind == "trial_start":
                agent.new_trial()
        for f in ("phase", "trial", "block", "disc_x", "disc_y", "holder", "passed_by", "received", "target_x"):
            setattr(world, f, getattr(task, f))
        world.target_y, world.sides = task.target_y, dict(task.sides)
        world.agent_hand = (agent.x, agent.y, agent.vx, agent.vy)
        if step % 2 == 0:
            for s in src.poll(1000.0 + t, world):
                hx = s.p
                h.update(repr((s.p, s.vel)).encode())
        fill_perception(per, "papac", task, (hx[0], hx[1], 0.0, 0.0))
        agent.step(per)
        step += 1
        t = step * params.dt
    return h.hexdigest()


@pytest.mark.parametrize("key", sorted(SIM))
def test_papac_sim_is_bit_identical_to_before(key):
    assert sim_digest(*key) == SIM[key]


def test_the_networked_simulated_human_without_a_bridge_is_bit_identical_to_before():
    assert source_digest() == SOURCE
    # And the digest does see the avoidance: with a bridge in the loop the person moves
    # differently (the test would pass vacuously otherwise).
    assert source_digest(bridged=True) != SOURCE


if __name__ == "__main__":
    for key in sorted(SIM):
        print(key, sim_digest(*key))
    print("source", source_digest())
