"""The tracker source interface: where the co-actor's hand positions come from.

A source is polled by the tracker bridge's loop; it returns the samples that became due
since the last poll.  Positions are in the table frame (m), velocities in m/s; a source
whose device reports in another frame converts before returning.  Sources that need to
see the world (the simulated human reacts to the disc and the agent's hand) get a
:class:`World` view that the bridge keeps up to date from the network.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from typing import Protocol

from papac_net.model.keepout import KeepOut
from papac_net.task.view import TaskView

Vec3 = tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class Sample:
    """One hand sample of one actor."""

    actor: str
    p: Vec3  # m, table frame
    vel: Vec3 | None = None  # m/s, table frame, if the device measures it


@dataclass(slots=True)
class World(TaskView):
    """What the bridge knows of the table: the task state and the agent's hand."""

    agent_hand: tuple[float, float, float, float] | None = None  # x, y, vx, vy; None if unknown
    agent_present: bool = False
    # A motion bridge moves the agent's hand (its state is fresh): a robot arm at the table.
    bridged: bool = False
    keep_out: KeepOut | None = None  # the arm's base, from the bridge's state (None: no body)


class TrackerSource(Protocol):
    """A stream of hand samples.  ``poll`` never blocks and never raises on bad input.

    ``rejected`` counts what the source dropped, by reason (the tracker bridge reports it
    on its status key under :attr:`input_key`); a source that cannot receive bad input
    leaves it empty.
    """

    name: str
    rejected: Counter[str]

    @property
    def input_key(self) -> str:
        """Where the source's input comes in, for logs and status (``osc/127.0.0.1:9000``)."""
        ...

    def poll(self, now: float, world: World) -> list[Sample]:
        """Samples due at monotonic time ``now`` (s)."""
        ...

    def close(self) -> None:
        """Release devices, sockets and threads (idempotent)."""
        ...
