"""A node's view of the authoritative task, rebuilt from ``task/state`` messages.

It has the attributes :func:`papac_net.sim.fill_perception` reads, so a hand model
perceives the networked task exactly as it perceives the in-process one.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


@dataclass(slots=True)
class TaskView:
    """The latest task state a node has accepted (table frame, m)."""

    phase: str = "idle"
    trial: int = -1
    block: int = -1
    disc_x: float = 0.0
    disc_y: float = 0.0
    holder: str | None = None
    passed_by: str | None = None
    received: bool = False
    target_x: float = 0.0
    target_y: float = 0.0
    sides: dict[str, str] = field(default_factory=dict)
    hands: dict[str, tuple[float, float, float]] = field(default_factory=dict)
    trials_completed: int = 0
    trials_total: int = 0
    seq: int = -1

    def apply(self, msg: Any) -> None:
        """Take a decoded ``task/state`` message (a ``TaskState``, validated by the codec)."""
        self.phase, self.trial, self.block = msg.phase, msg.trial, msg.block
        disc = msg.disc
        if disc is not None:
            self.disc_x, self.disc_y = disc.p[0], disc.p[1]
            self.holder, self.passed_by = disc.holder, disc.passed_by
        else:
            self.holder = self.passed_by = None
        target = msg.target
        if target is not None:
            self.target_x, self.target_y = target.p[0], target.p[1]
        self.received = msg.received is True  # absent (UNSET): not received
        self.sides = dict(msg.sides)
        self.hands = dict(msg.hands) if msg.hands else {}
        self.trials_completed, self.trials_total = msg.trials_completed, msg.trials_total
        self.seq = msg.seq


def state_fields(task: Any, hands: dict[str, tuple[float, float, float]]) -> dict[str, Any]:
    """The ``task/state`` body for a :class:`~papac_net.task.Task` (without the header)."""
    live = task.phase in ("free", "held")
    rec = task.records[-1] if task.records else None
    return {
        "trial": task.trial,
        "block": task.block,
        "phase": task.phase,
        "disc": {"p": [task.disc_x, task.disc_y, 0.0], "holder": task.holder, "passed_by": task.passed_by}
        if live
        else None,
        "target": {"index": rec.target, "p": [task.target_x, task.target_y]} if (live and rec) else None,
        "sides": dict(task.sides),
        "trials_completed": task.trials_completed,
        "trials_total": task.trials_total,
        "received": bool(task.received),
        "hands": {a: list(p) for a, p in hands.items()},
    }
