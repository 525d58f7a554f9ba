"""A simulated human co-actor: a model of a person, not a person.

It is the same family of dynamics as PAPAc (``HandAgent``) with human parameters
(``ModelParams.human``), plus what PAPAc does not have:

- a perception-action delay: the hand acts on the world as it was ``delay_s`` ago (the
  disc, the target, the co-actor's hand), through a delay line of :class:`Perception`
  snapshots;
- motor noise on the heading and speed accelerations and a per-movement jitter of the
  speed gain (``NoiseParams``);
- noisy pick and pass decisions (``DecisionParams.noise``), kept with hysteresis like
  PAPAc's.

The pass cluster centres default to the human-human figures of the paper (side A
(0.24, 0.62), side B (0.33, 0.18)).  It drives the ``sim`` tracker source on the network.
"""

from __future__ import annotations

from collections import deque
from dataclasses import fields
from operator import attrgetter

from papac_net.model.agent import HandAgent, Perception
from papac_net.model.params import HandModelParams

_FIELDS = tuple(f.name for f in fields(Perception))
_snapshot = attrgetter(*_FIELDS)


class SimulatedHuman(HandAgent):
    """A HandAgent that perceives through a delay line."""

    __slots__ = ("_line", "_delay_steps")

    def __init__(
        self, params: HandModelParams, dt: float = 0.001, seed: int = 0, record_submovements: bool = False
    ) -> None:
        super().__init__(params, dt=dt, seed=seed, record_submovements=record_submovements)
        self._delay_steps = int(round(params.noise.delay_s / dt))
        self._line: deque[Perception] = deque()

    def step(self, per: Perception) -> None:
        """Record what is true now; act on what was true ``delay_s`` ago."""
        if self._delay_steps == 0:
            HandAgent.step(self, per)
            return
        line = self._line
        line.append(Perception(*_snapshot(per)))  # a copy: the caller reuses ``per``
        # Until the line is full the person acts on the oldest scene it has taken in.
        HandAgent.step(self, line.popleft() if len(line) > self._delay_steps else line[0])
