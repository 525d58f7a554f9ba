"""The continuous joint pick-and-place task as a state machine.

It does not care who moves the hands: every :meth:`Task.step` takes the time and each
actor's hand position, applies the rules and returns what happened.

    idle --(pause over)--> free --(contact)--> held --(at target)--> idle ...
                            ^                    |
                            +----(lift: pass)----+

- A disc appears at ``disc_x`` and a random y in ``disc_y_range``.
- A pick-up is contact: a hand at most ``contact_height`` above the table and within
  ``contact_radius`` of a free disc (the nearest such hand when two touch it).
- A held disc follows its holder's hand; lifting the hand above ``contact_height``
  releases it where it is (a pass).  It stays there until someone picks it up.
- The trial completes when the disc's centre is within ``target_radius`` of its target.
- Targets are balanced and shuffled within each block; sides switch between blocks.
- A trial running longer than ``max_trial_s`` is abandoned (recorded incomplete).
- ``practice_trials`` practice trials come first (block 0, balanced targets of their
  own), recorded and marked ``practice``.

The randomised session (targets, blocks, disc positions) is :func:`session_plan`, a pure
function of the protocol, the trial count and the seed, so a session resumed at trial
``k`` (``Task(..., start_at=k)``) runs exactly the trials it would have run.
"""

from __future__ import annotations

import math
import random
from collections.abc import Mapping
from dataclasses import dataclass

from papac_net.task.layout import Layout, Protocol
from papac_net.task.record import TrialRecord

Hand = tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class Event:
    """Something that happened on the table at time ``t`` (s)."""

    kind: str  # block_start | trial_start | pick | pass | complete | abandon | session_end
    t: float
    trial: int
    actor: str | None = None
    x: float = 0.0
    y: float = 0.0


def block_sizes(total: int, blocks: int) -> list[int]:
    """Split ``total`` trials into ``blocks`` blocks differing by at most one trial."""
    if total < 0 or blocks < 1:
        raise ValueError("total must be >= 0 and blocks >= 1")
    blocks = min(blocks, total) or 1
    base, extra = divmod(total, blocks)
    return [base + (1 if i < extra else 0) for i in range(blocks)]


def balanced_targets(n: int, n_targets: int, rng: random.Random, extras: list[int] | None = None) -> list[int]:
    """``n`` target indices, each target equally often (remainder drawn at random), shuffled.

    ``extras``: how many remainder trials each target has had so far this session
    (updated in place).  The remainder then goes to the targets that have had the fewest,
    so successive blocks balance the session too: 7 trials on 7 targets in blocks of 4
    and 3 use each target once."""
    full, rem = divmod(n, n_targets)
    seq = [i for i in range(n_targets) for _ in range(full)]
    if extras is None:
        seq += rng.sample(range(n_targets), rem)
    else:
        chosen: set[int] = set()
        for _ in range(rem):
            free = [t for t in range(n_targets) if t not in chosen]
            fewest = min(extras[t] for t in free)
            t = rng.choice([t for t in free if extras[t] == fewest])
            chosen.add(t)
            extras[t] += 1
            seq.append(t)
    rng.shuffle(seq)
    return seq


@dataclass(frozen=True, slots=True)
class SessionPlan:
    """Every trial of a session, decided up front: ``schedule[i]`` is trial ``i``'s
    (block, target index), ``disc_y[i]`` its disc's y (m); the first ``practice`` trials
    are practice trials."""

    schedule: tuple[tuple[int, int], ...]
    disc_y: tuple[float, ...]
    practice: int


def session_plan(layout: Layout, protocol: Protocol, trials: int | None = None, seed: int = 0) -> SessionPlan:
    """The randomised trial sequence for ``trials`` experimental trials (default: the
    protocol's ``blocks * trials_per_block``) after the protocol's practice trials.

    Pure: the same arguments give the same plan, whatever trial a session starts at."""
    rng = random.Random(seed)
    total = protocol.blocks * protocol.trials_per_block if trials is None else trials
    n_targets = len(layout.target_y)
    experimental: list[tuple[int, int]] = []
    extras = [0] * n_targets  # blocks' remainders go to different targets: the session balances too
    for b, n in enumerate(block_sizes(total, protocol.blocks)):
        experimental += [(b, tgt) for tgt in balanced_targets(n, n_targets, rng, extras)]
    # Drawn after the experimental ones, so that no practice leaves the sequence unchanged.
    practice = [(0, tgt) for tgt in balanced_targets(protocol.practice_trials, n_targets, rng)]
    schedule = practice + experimental
    lo, hi = layout.disc_y_range
    disc_y = tuple(rng.uniform(lo, hi) for _ in schedule)
    return SessionPlan(tuple(schedule), disc_y, len(practice))


def sides_at(actors: tuple[str, str], protocol: Protocol, block: int) -> dict[str, str]:
    """Which side each actor stands on in ``block`` (the first actor starts on A)."""
    a, b = actors
    swapped = protocol.switch_sides and block > 0 and block % 2 == 1
    return {a: "B", b: "A"} if swapped else {a: "A", b: "B"}


class Task:
    """The authoritative table state for two actors."""

    def __init__(
        self,
        layout: Layout,
        protocol: Protocol,
        actors: tuple[str, str],
        trials: int | None = None,
        seed: int = 0,
        path_dt: float = 0.01,
        start_at: int = 0,
        completed_before: int = 0,
        retry_trial: int | None = None,
    ) -> None:
        """``start_at``: the first trial to run (a resumed session; earlier trials are
        recorded elsewhere, ``completed_before`` of them completed); ``retry_trial``: a
        trial that was interrupted and is run again (its record is marked ``retry``)."""
        if len(actors) != 2 or actors[0] == actors[1]:
            raise ValueError("the task needs two distinct actor names")
        self.layout, self.protocol, self.actors = layout, protocol, actors
        plan = session_plan(layout, protocol, trials, seed)
        self.schedule: list[tuple[int, int]] = list(plan.schedule)  # (block, target) per trial
        self.disc_ys = plan.disc_y
        self.practice_trials = plan.practice
        self.trials_total = len(self.schedule)
        if not 0 <= start_at <= self.trials_total:
            raise ValueError(f"start_at must be within 0..{self.trials_total}, got {start_at}")
        self.path_dt = path_dt
        self.records: list[TrialRecord] = []
        self.completed_before = completed_before
        self.retry_trial = retry_trial
        self.phase = "idle"  # idle | free | held | done
        self.trial = start_at - 1  # index of the current (or last) trial
        self.block = self.schedule[start_at - 1][0] if start_at > 0 else -1
        self.sides: dict[str, str] = sides_at(actors, protocol, max(self.block, 0))
        self.disc_x = self.disc_y = 0.0
        self.target_x = self.target_y = 0.0
        self.holder: str | None = None
        self.passed_by: str | None = None  # who released the free disc in a pass
        self.received = False  # the holder got the disc by a pass
        self._t_idle_until = 0.0
        self._next_path_t = 0.0
        self._started = False

    # ---------------------------------------------------------------- queries
    @property
    def current(self) -> TrialRecord | None:
        """The record of the trial in progress, if one is."""
        return self.records[-1] if self.records and self.phase in ("free", "held") else None

    @property
    def trials_completed(self) -> int:
        return self.completed_before + sum(1 for r in self.records if r.completed)

    @property
    def done(self) -> bool:
        return self.phase == "done"

    # ------------------------------------------------------------------ rules
    def step(self, t: float, hands: Mapping[str, Hand]) -> list[Event]:
        """Apply the rules at time ``t`` (s) given each actor's hand (m); return events."""
        if not self._started:
            self._started = True
            self._t_idle_until = t
        phase = self.phase
        if phase == "done":
            return []
        if phase == "idle":
            return self._maybe_start(t) if t >= self._t_idle_until else []
        events: list[Event] = []
        lay = self.layout
        rec = self.records[-1]
        if t >= self._next_path_t:
            self._next_path_t = t + self.path_dt
            for a, h in hands.items():
                rec.paths.setdefault(a, []).append((t, h[0], h[1], h[2]))
        if phase == "free":
            best, best_d = None, lay.contact_radius
            for a, (hx, hy, hz) in hands.items():
                if hz <= lay.contact_height:
                    d = math.hypot(hx - self.disc_x, hy - self.disc_y)
                    if d <= best_d:
                        best, best_d = a, d
            if best is not None:
                self.received = self.passed_by is not None and self.passed_by != best
                self.holder, self.passed_by, self.phase = best, None, "held"
                rec.picks.append((t, best))
                if rec.first_picker is None:
                    rec.first_picker, rec.t_first_pick = best, t
                events.append(Event("pick", t, self.trial, best, self.disc_x, self.disc_y))
        elif phase == "held" and self.holder in hands:
            # (A holder whose hand is unknown just now keeps the disc where it was.)
            hx, hy, hz = hands[self.holder]  # type: ignore[index]
            if hz > lay.contact_height:
                events.append(Event("pass", t, self.trial, self.holder, self.disc_x, self.disc_y))
                rec.passes.append((t, self.holder, self.disc_x, self.disc_y))  # type: ignore[arg-type]
                self.passed_by, self.holder, self.received, self.phase = self.holder, None, False, "free"
            else:
                self.disc_x, self.disc_y = hx, hy
        if math.hypot(self.disc_x - self.target_x, self.disc_y - self.target_y) <= lay.target_radius:
            rec.completed, rec.completed_by, rec.t_end = True, self.holder or self.passed_by, t
            events.append(Event("complete", t, self.trial, rec.completed_by, self.disc_x, self.disc_y))
            self._end_trial(t)
        elif t - rec.t_start > self.protocol.max_trial_s:
            rec.t_end = t
            events.append(Event("abandon", t, self.trial, None, self.disc_x, self.disc_y))
            self._end_trial(t)
        if self.phase == "done":
            events.append(Event("session_end", t, self.trial))
        return events

    def abort(self, t: float) -> list[Event]:
        """End the session now, between trials (an experimenter's abort); its events."""
        if self.phase in ("free", "held"):
            raise RuntimeError("abort between trials only: a trial is running")
        if self.phase == "done":
            return []
        self.phase = "done"
        return [Event("session_end", t, self.trial)]

    def _end_trial(self, t: float) -> None:
        self.holder, self.passed_by, self.received = None, None, False
        self.phase = "done" if self.trial + 1 >= self.trials_total else "idle"
        self._t_idle_until = t + self.protocol.inter_trial_s

    def _maybe_start(self, t: float) -> list[Event]:
        if self.trial + 1 >= self.trials_total:
            self.phase = "done"
            return [Event("session_end", t, self.trial)]
        events: list[Event] = []
        block, target = self.schedule[self.trial + 1]
        if block != self.block:
            self.sides = sides_at(self.actors, self.protocol, block)
            self.block = block
            events.append(Event("block_start", t, self.trial + 1))
            if self.protocol.block_pause_s > 0 and self.trial >= 0:
                # The actors walk round the table before the block's first disc appears.
                self._t_idle_until = t + self.protocol.block_pause_s
                return events
        self.trial += 1
        self.disc_x, self.disc_y = self.layout.disc_x, self.disc_ys[self.trial]
        self.target_x, self.target_y = self.layout.target(target)
        self.holder, self.passed_by, self.received = None, None, False
        self.phase = "free"
        rec = TrialRecord(self.trial, block, target, self.disc_y, dict(self.sides), t)
        rec.practice = self.trial < self.practice_trials
        rec.retry = self.trial == self.retry_trial
        self.records.append(rec)
        self._next_path_t = t
        events.append(Event("trial_start", t, self.trial, None, self.disc_x, self.disc_y))
        return events
