"""The simulated human co-actor as a tracker source: closes the loop through the network.

It runs :class:`papac_net.model.SimulatedHuman` in real time with the model's fixed step,
perceiving the task state and the agent's hand from the network (through the bridge's
:class:`World`), and reports its hand at the tracker rate.  It stands where the task
says (``sides``) and re-draws its rest and pass locations at every new trial.

When the task seats it on the other side with a robot arm at the table (``World.bridged``),
the person walks round the table: for
:data:`WALK_S` the hand is off the table, beyond its far end (:data:`WALK_OFF_M`), and it
comes back at the new side's resting place once the agent's hand is at least
:data:`ROOM_M` from there (a robot arm brakes and relocates meanwhile), or after
:data:`WALK_MAX_S`.  A hand that jumped onto the new side at once landed next to an arm
still braking on it: the whole loop's only separation violations.

With a motion bridge in the loop (``World.bridged``: the agent's hand is a robot arm's)
the person avoids that hand as people do a robot's: its own moving-obstacle term and
clearance (``[human.avoid]``, papac_net/model/avoid.py and margin.py), keeps its hand on
the table, and puts no pass down against the arm's base (its keep-out zone, from the
bridge's state).  Without one (an avatar-free demo, ``papac sim``) it moves exactly as
before.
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

WALK_S = 1.0
"""s: walking round to the other side, hand off the table (the protocol's block pause)."""
WALK_MAX_S = 3.0
"""s: at most this long off the table, whatever the agent's hand does."""
WALK_OFF_M = 0.3
"""m: where the walking hand is, beyond the table's end (x = length / 2 + this, mid-width, 0.3 m up)."""
ROOM_M = 0.3
"""m: the agent's hand is at least this far from the new resting centre before the hand comes back."""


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
        self._walk: tuple[float, str] | None = None  # (since, to side) while walking round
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
        if side is not None and side != self._side and (self._walk is None or self._walk[1] != side):
            if world.bridged:
                self._walk = (now, side)  # a new block: walk round to the other side
            else:
                self._seat(side)  # no arm at the table: as before, at once
        if self._walk is not None:
            if not self._back(now, world):
                return self._walking(now)
            self._seat(self._walk[1])
            self._walk, self._t = None, now
        if world.trial != self._trial and world.phase in ("free", "held"):
            self._trial = world.trial
            self.hand.new_trial()
        fill_perception(self._per, self.actor, world, world.agent_hand, present=world.agent_present)
        self._per.avoid = world.bridged  # s_p stays nan: a person keeps its own clearance
        # Going round a robot's hand, eq 6's arc can swing wide of the table's edge; a person
        # sliding a disc keeps it on the table (the agent's own hand is bounded the same way).
        self.hand.table = self.layout.bounds if world.bridged else None
        self._per.co_keep_out = world.keep_out if world.bridged else None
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

    def _back(self, now: float, world: World) -> bool:
        """Whether the walk round is over: long enough, and room at the new resting place."""
        since, side = self._walk  # type: ignore[misc]
        if now - since < WALK_S:
            return False
        if now - since >= WALK_MAX_S or world.agent_hand is None:
            return True
        cx, cy = self.layout.side(side).rest_centre
        ax, ay = world.agent_hand[0], world.agent_hand[1]
        return (ax - cx) ** 2 + (ay - cy) ** 2 >= ROOM_M**2

    def _walking(self, now: float) -> list[Sample]:
        """The hand off the table while the person walks round, at the tracker rate."""
        if now < self._next_out:
            return []
        self._next_out = max(self._next_out + self.period, now - self.period)
        return [Sample(self.actor, (self.layout.length / 2 + WALK_OFF_M, self.layout.width / 2, 0.3), (0.0, 0.0, 0.0))]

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
