"""The simulated human co-actor as a tracker source: closes the loop through the network.

It runs :class:`papac_net.model.SimulatedHuman` in real time with the model's fixed step,
perceiving the task state and the agent's hand from the network (through the bridge's
:class:`World`), and reports its hand at the tracker rate.  It stands where the task
says (``sides``) and re-draws its rest and pass locations at every new trial.

With a motion bridge in the loop (``World.bridged``: the agent's hand is a robot arm's)
the person avoids that hand as people do a robot's: its own moving-obstacle term and
clearance (``[human.avoid]``, papac_net/model/avoid.py and margin.py).  Without one (an
avatar-free demo, ``papac sim``) it moves exactly as before.
"""

from __future__ import annotations

import argparse
from collections import Counter

from bridges.tracker.sources.base import Sample, World
from papac_net.argtypes import float_in, input_file
from papac_net.config import load_toml
from papac_net.model import ModelParams, Perception, Seat, SimulatedHuman
from papac_net.sim import fill_perception
from papac_net.task import Layout, load_task_config


class SimHumanSource:
    """A simulated person's right hand."""

    name = "sim"
    input_key = "sim"

    def __init__(self, actor: str, params: ModelParams, layout: Layout, seed: int = 0, rate_hz: float = 120.0) -> None:
        self.rejected: Counter[str] = Counter()  # a simulation has no bad input
        self.actor = actor
        self.layout = layout
        self.hand = SimulatedHuman(params.human, dt=params.dt, seed=seed)
        self.dt = params.dt
        self.period = 1.0 / rate_hz
        self._per = Perception()
        self._t: float | None = None  # model time reached (monotonic s)
        self._next_out = 0.0
        self._side: str | None = None
        self._trial = -1
        self._seat(layout_side="B")

    def _seat(self, layout_side: str) -> None:
        sl = self.layout.side(layout_side)
        self.hand.seat(Seat(layout_side, sl.rest_centre, sl.rest_size), place_at_rest=True)
        self.hand.new_trial()
        self._side = layout_side

    def poll(self, now: float, world: World) -> list[Sample]:
        if self._t is None:
            self._t = self._next_out = now
        side = world.sides.get(self.actor)
        if side is not None and side != self._side:
            self._seat(side)  # a new block: walk round to the other side
        if world.trial != self._trial and world.phase in ("free", "held"):
            self._trial = world.trial
            self.hand.new_trial()
        fill_perception(self._per, self.actor, world, world.agent_hand, present=world.agent_present)
        self._per.avoid = world.bridged  # s_p stays nan: a person keeps its own clearance
        # Catch the model up with the wall clock in fixed steps; never more than 0.1 s at
        # once, so a stalled process resumes instead of fast-forwarding a whole trial.
        steps = min(int((now - self._t) / self.dt), int(0.1 / self.dt))
        for _ in range(steps):
            self.hand.step(self._per)
        self._t = now if steps == int(0.1 / self.dt) else self._t + steps * self.dt
        if now < self._next_out:
            return []
        self._next_out = max(self._next_out + self.period, now - self.period)
        h = self.hand
        return [Sample(self.actor, (h.x, h.y, h.z), h.velocity)]

    def close(self) -> None:
        pass


def add_args(g: argparse._ArgumentGroup) -> None:
    """``--source sim`` options."""
    g.add_argument("--rate", type=float_in(1, 1000), default=120.0, help="sim: sample rate (Hz), 1..1000")
    g.add_argument("--seed", type=int, default=0, help="sim: seed")
    g.add_argument("--params", type=input_file, default=None, help="sim: model parameters TOML")
    g.add_argument("--layout", type=input_file, default=None, help="sim: layout TOML")


def make(args: argparse.Namespace) -> SimHumanSource:
    """The ``papac.tracker_sources`` plug-in ``sim``: a simulated person."""
    params = load_toml(ModelParams, args.params)
    return SimHumanSource(args.actor, params, load_task_config(args.layout).layout, args.seed, args.rate)
