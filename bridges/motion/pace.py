"""PAPAc alone at the table with an arm: its reach and carry times, and where they go.

One process, no network: the agent node's period (``AgentLoop``, 125 Hz) drives a hand,
and the task's part is played here (the pick when the hand is within the contact radius
and height of the disc, the end within the target's radius).  The hand is

* the simulated arm behind the real ``BridgeCore`` (1 kHz periods; :func:`reach_and_carry`),
* or a perfect one, at the model's setpoint one agent period after it was sent
  (:func:`model_reach_and_carry`): the model's own pace, with or without the arm's
  keep-out zone, and with or without the node's leash of the real hand.

:func:`measure_pace` lays those side by side over ``PACE_SCENES``, with the arm's bound
(``path_time``: the least time along the arm's commanded paths within its joint limits),
so that a trial's time splits into the model's pace, the way round the arm's base, the
leash and the arm itself (docs/fidelity.md).

    python -m bridges.motion.bench pace
"""

from __future__ import annotations

import logging
import math
import platform
from collections.abc import Sequence
from types import SimpleNamespace
from typing import Any, NamedTuple

import numpy as np

from bridges.motion.bridge import BridgeConfig, BridgeCore
from bridges.motion.limits import MotionLimits
from bridges.motion.separation import SeparationConfig

AGENT_PERIOD_S = 0.008  # 125 Hz: close to the agent's 120 Hz and a whole number of bridge periods
BRIDGE_PERIOD_S = 0.001
#: Where the harness's clock starts (s).  The node counts model steps from clock
#: differences, whose rounding depends on the clock's magnitude: started at the machine's
#: monotonic time, a run's figures moved by tens of milliseconds from one boot to the next.
CLOCK_ORIGIN_S = 1000.0

PACE_SCENES = (
    (0.2787, 0, None), (0.2787, 4, None), (0.3483, 2, None), (0.418, 1, None),
    (0.418, 3, None), (0.4877, 4, None), (0.5573, 0, None), (0.5573, 2, None),
    (0.30, 1, (0.15, 0.08)), (0.45, 3, (0.15, 0.08)), (0.52, 4, (0.15, 0.22)), (0.33, 2, (0.15, 0.22)),
    (0.40, 0, (0.45, 0.08)), (0.50, 2, (0.45, 0.08)), (0.29, 3, (0.45, 0.22)), (0.55, 1, (0.45, 0.22)),
)  # fmt: skip
"""(disc y m, target index, where the hand rests on side A: x, y m, None for the centre):
discs and targets across their ranges, rests at the resting region's corners."""


class AloneRun(NamedTuple):
    """One run: PAPAc's reach and carry (s, None for a phase not ended; the reach is 0
    when it started holding the disc), the workspace guard's brakes, the lowest commanded
    tool z (m), the stops seen (agent periods that found the bridge stopped after one that
    did not), and the hand's path: (t s, x, y, z m) each agent period."""

    reach_s: float | None
    carry_s: float | None
    brakes: int
    lowest_z_m: float
    stops: int
    path: tuple[tuple[float, float, float, float], ...] = ()
    side: str = "A"


class _ArmHand:
    """The simulated arm behind the bridge core, driven one agent period at a time."""

    def __init__(
        self, arm_cls: Any, start: tuple[float, float, float], cfg: BridgeConfig | None = None, side: str = "A"
    ) -> None:
        self.arm = arm_cls(side, start=start)
        self.arm.start()
        cfg = BridgeConfig(require_human=False) if cfg is None else cfg
        self.core = BridgeCore(MotionLimits(), SeparationConfig(), cfg, self.arm.actual(), arm=self.arm)
        self.keep_out = self.arm.keep_out
        self.mode, self.held, self.lowest_z = "tracking", False, 0.0

    def hand(self) -> tuple[float, float, float]:
        return self.arm.actual()

    @property
    def brakes(self) -> int:
        return self.core.counters["workspace_brakes"]

    def follow(self, t: float, p: Sequence[float], vel: Sequence[float]) -> tuple[float, float, float]:
        """Offer the setpoint at ``t`` (s), run the bridge's periods; the commanded tool point (m)."""
        self.core.offer_setpoint(t, p, vel)
        for n in range(round(AGENT_PERIOD_S / BRIDGE_PERIOD_S)):
            cmd = self.core.step(t + n * BRIDGE_PERIOD_S, self.arm.actual())
            self.arm.command_joints(*cmd.joints)
            self.lowest_z = min(self.lowest_z, cmd.p[2])
        self.mode, self.held = str(cmd.mode), cmd.held
        return cmd.p


class _PerfectHand:
    """A hand that is where the model's last setpoint put it: no arm, no bridge."""

    mode, held, lowest_z, brakes = "tracking", False, 0.0, 0

    def __init__(self, start: tuple[float, float, float], keep_out: Any) -> None:
        self.p, self.keep_out = start, keep_out

    def hand(self) -> tuple[float, float, float]:
        return self.p

    def follow(self, t: float, p: Sequence[float], vel: Sequence[float]) -> tuple[float, float, float]:
        self.p = (float(p[0]), float(p[1]), float(p[2]))
        return self.p


def _run(
    hand: Any,
    disc_y: float,
    target: int,
    start: tuple[float, float, float],
    holding: bool,
    agent: Any,
    leashed: bool,
    seconds: float,
    side: str = "A",
) -> AloneRun:
    from papac_net.model import HandAgent, ModelParams
    from papac_net.nodes.agent_node import AgentLoop, Inputs
    from papac_net.task import load_task_config

    class Outbox:
        def __init__(self) -> None:
            self.last: dict[str, Any] = {}

        def send(self, **fields: Any) -> None:
            self.last = fields

    layout = load_task_config().layout
    inp, sp, params = Inputs(), Outbox(), ModelParams()
    node = SimpleNamespace(log=logging.getLogger("pace"), inbox=SimpleNamespace(rejected_counts=dict))
    model = HandAgent(params.agent if agent is None else agent, dt=params.dt)
    # Bridged only when leashed: otherwise the node neither leashes the model nor
    # re-anchors it to the hand, as for papac sim's agent.
    loop = AgentLoop("papac", model, inp, layout, node, 0.25, sp, Outbox(), None, leashed)
    loop.model_t = loop.last_tick = CLOCK_ORIGIN_S
    v = inp.view
    tx, ty = layout.target_x, layout.target_y[target]
    other = "B" if side == "A" else "A"
    v.sides, v.hands, v.trial, v.phase, v.holder = {"papac": side, "human": other}, {"papac": start}, 0, "free", None
    v.disc_x, v.disc_y, v.target_x, v.target_y = layout.disc_x, disc_y, tx, ty
    t_pick: float | None = None
    if holding:
        t_pick, v.phase, v.holder, v.disc_x, v.disc_y = 0.0, "held", "papac", start[0], start[1]
    inp.keep_out = hand.keep_out
    t, prev, stops = loop.model_t, start, 0
    path: list[tuple[float, float, float, float]] = [(0.0, *start)]
    moving = ("tracking", "slowed")
    for k in range(int(seconds / AGENT_PERIOD_S)):
        p = hand.hand()
        on_table = p[2] < layout.contact_height
        with inp.lock:
            if leashed:
                speed = math.hypot(p[0] - prev[0], p[1] - prev[1]) / AGENT_PERIOD_S
                inp.actual, inp.actual_arrival = (p[0], p[1], p[2], speed), t
                inp.bridge_mode, inp.bridge_held, inp.bridge_arrival = hand.mode, hand.held, t
                inp.wall_brakes = hand.brakes
            v.hands = {"papac": p}
            near_disc = math.hypot(p[0] - v.disc_x, p[1] - v.disc_y) < layout.contact_radius
            if t_pick is None and on_table and near_disc:
                t_pick, v.phase, v.holder = k * AGENT_PERIOD_S, "held", "papac"
            if t_pick is not None:
                v.disc_x, v.disc_y = p[0], p[1]
        prev = p
        if t_pick is not None and on_table and math.hypot(p[0] - tx, p[1] - ty) < layout.target_radius:
            return AloneRun(t_pick, k * AGENT_PERIOD_S - t_pick, hand.brakes, hand.lowest_z, stops, tuple(path), side)
        loop.tick(t)
        was = hand.mode
        cmd_p = hand.follow(t, sp.last["p"], sp.last["vel"])
        path.append(((k + 1) * AGENT_PERIOD_S, *cmd_p))
        stops += was in moving and hand.mode not in moving
        t += AGENT_PERIOD_S
    return AloneRun(t_pick, None, hand.brakes, hand.lowest_z, stops, tuple(path), side)


def _start(rest: tuple[float, float] | None) -> tuple[float, float, float]:
    from papac_net.task import load_task_config

    return (*(rest or load_task_config().layout.side("A").rest_centre), 0.0)


def _on_side(
    side: str, disc_y: float, target: int, start: tuple[float, float, float]
) -> tuple[float, int, tuple[float, float, float]]:
    """A side-A scene (disc y m, target index, start m) as it is on ``side``: side B mirrors
    side A in y, so its disc, target and start are the mirror images."""
    from papac_net.task import load_task_config

    if side == "A":
        return disc_y, target, start
    layout = load_task_config().layout
    return layout.width - disc_y, len(layout.target_y) - 1 - target, (start[0], layout.width - start[1], start[2])


def reach_and_carry(
    arm_cls: Any,
    disc_y: float,
    target: int,
    rest: tuple[float, float] | None = None,
    seconds: float = 8.0,
    *,
    holding_at: tuple[float, float] | None = None,
    agent: Any = None,
    bridge: BridgeConfig | None = None,
    side: str = "A",
) -> AloneRun:
    """PAPAc on the simulated arm ``arm_cls`` behind the bridge core: from its rest to the
    disc at ``disc_y`` (m), then to target ``target`` (an index), a scene given as on side A.

    ``rest``: where the hand starts (x, y m; default the resting region's centre);
    ``holding_at``: start there holding the disc instead (``disc_y`` is then unused);
    ``agent``: the ``AgentParams`` (default the model's); ``bridge``: the bridge core's
    configuration (default: the shipped one, in solo mode); ``side``: the side the arm and
    PAPAc are on ("B": the scene mirrored in y).  The node leashes the model to the arm's
    measured hand, as in the whole loop."""
    disc_y, target, start = _on_side(side, disc_y, target, _start(holding_at or rest))
    hand = _ArmHand(arm_cls, start, bridge, side)
    return _run(hand, disc_y, target, start, holding_at is not None, agent, True, seconds, side)


def model_reach_and_carry(
    disc_y: float,
    target: int,
    rest: tuple[float, float] | None = None,
    *,
    keep_out: Any = None,
    leashed: bool = False,
    seconds: float = 8.0,
) -> AloneRun:
    """The same scene with a perfect hand: the model's own reach and carry (s).

    ``keep_out``: an arm's zone to go round (a ``KeepOut``; None: none); ``leashed``:
    the node leashes the model to that hand (one agent period behind it) as it does an arm's."""
    start = _start(rest)
    return _run(_PerfectHand(start, keep_out), disc_y, target, start, False, None, leashed, seconds)


def _means(runs: Sequence[AloneRun]) -> dict[str, Any]:
    done = [r for r in runs if r.reach_s is not None and r.carry_s is not None]
    return {
        "reach_s": float(np.mean([r.reach_s for r in done])) if done else math.nan,
        "carry_s": float(np.mean([r.carry_s for r in done])) if done else math.nan,
        "not_ended": len(runs) - len(done),
        "workspace_brakes": sum(r.brakes for r in runs),
        "lowest_z_m": min(r.lowest_z_m for r in runs),
    }


def arm_bound(arm_cls: Any, run: AloneRun) -> tuple[float, float]:
    """The arm's bound (s) on ``run``'s reach and carry: ``path_time`` along its commanded
    tool path, split at the pick, each leaving and arriving at the speeds it had there."""
    from bridges.motion.path_time import end_speeds, path_time

    if run.reach_s is None or run.carry_s is None:
        return math.nan, math.nan
    arm = arm_cls(run.side, start=run.path[0][1:4])
    reach = [x for x in run.path if x[0] <= run.reach_s + 1e-9]
    carry = [x for x in run.path if x[0] >= run.reach_s - 1e-9]
    b_reach, near = path_time(arm, [x[1:4] for x in reach], speeds=end_speeds(reach))
    b_carry, _ = path_time(arm, [x[1:4] for x in carry], near, speeds=end_speeds(carry))
    return b_reach, b_carry


def measure_pace() -> dict[str, Any]:
    """Mean reach and carry (s) over ``PACE_SCENES`` for each simulated arm: the model with a
    perfect hand (straight, round the arm's base, and leashed too), the arm with the joint
    targets ahead of the goal and at it (``LOOKAHEAD_S`` 0) and along the setpoints' joint
    path (``bridge.path_tracking``), both also with the arm on side B (the scenes mirrored),
    and the arm's bound on its paths."""
    from bridges.motion import joint_smoother
    from bridges.motion.drivers.sim_arm import SimArm
    from bridges.motion.drivers.sim_panda import SimPanda

    out: dict[str, Any] = {"machine": platform.machine(), "python": platform.python_version()}
    straight = [model_reach_and_carry(dy, ti, rest) for dy, ti, rest in PACE_SCENES]
    out["model_straight"] = _means(straight)
    ahead = joint_smoother.LOOKAHEAD_S
    try:
        for name, cls in (("ur5e", SimArm), ("panda", SimPanda)):
            ko = cls("A").keep_out
            for label, leashed in (("model_round", False), ("model_leashed", True)):
                runs = [model_reach_and_carry(dy, ti, r, keep_out=ko, leashed=leashed) for dy, ti, r in PACE_SCENES]
                out[f"{name}_{label}"] = _means(runs)
            for label, h in (("ahead", ahead), ("at_goal", 0.0)):
                joint_smoother.LOOKAHEAD_S = h
                runs = [reach_and_carry(cls, dy, ti, rest) for dy, ti, rest in PACE_SCENES]
                out[f"{name}_{label}"] = _means(runs)
                if label == "ahead":
                    bounds = np.array([arm_bound(cls, r) for r in runs], dtype=float)
                    out[f"{name}_bound"] = {
                        "reach_s": float(np.nanmean(bounds[:, 0])),
                        "carry_s": float(np.nanmean(bounds[:, 1])),
                        "unbounded": int(np.isnan(bounds).any(axis=1).sum()),
                    }
            joint_smoother.LOOKAHEAD_S = ahead  # as shipped from here on
            path = BridgeConfig(require_human=False, path_tracking=True)
            out[f"{name}_path"] = _means([reach_and_carry(cls, dy, ti, r, bridge=path) for dy, ti, r in PACE_SCENES])
            for label, cfg in (("ahead", None), ("path", path)):  # the loop runs half its trials on side B
                runs = [reach_and_carry(cls, dy, ti, r, bridge=cfg, side="B") for dy, ti, r in PACE_SCENES]
                out[f"{name}_{label}_side_b"] = _means(runs)
            a, b = out[f"{name}_ahead"], out[f"{name}_at_goal"]
            out[f"{name}_ratio"] = (a["reach_s"] + a["carry_s"]) / (b["reach_s"] + b["carry_s"])
    finally:
        joint_smoother.LOOKAHEAD_S = ahead
    return out
