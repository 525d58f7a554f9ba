"""PAPAc setting off again after the motion bridge stopped its arm (the close leash).

The agent node's period (``AgentLoop``) drives the real ``BridgeCore`` and the simulated
Panda-like arm (MuJoCo physics, ruckig over the joints) in one process, with no network
(``pace.reach_and_carry``): each agent period the loop reads the arm's measured hand and
the bridge's mode, the bridge takes the setpoint and runs its 1 kHz periods.  The scene
is one seen in the whole loop: PAPAc carries a disc from near its edge of the table towards the nearest target,
a move the arm makes mostly with its shoulder and elbow.  Starting from rest, the joint
targets of a model that runs ahead of the arm are reached only late (ruckig's
time-synchronised profiles wait), the tool dips under the table's plane, the workspace
guard brakes, and the restart does the same: brake and go, the disc never placed.
Three answers, each enough alone: the node's close leash for a while after a brake and go
(``follow.close_leash``), the bridge's joint targets a moment ahead of the IK goal
(``joint_smoother.LOOKAHEAD_S``), with which the late start does not happen at all, and
the joint targets carried clear of the table while moving (the bridge's ``transit_lift_m``).
"""

import dataclasses

from bridges.motion import joint_smoother
from bridges.motion.bridge import BridgeConfig
from bridges.motion.drivers.sim_panda import SimPanda
from bridges.motion.pace import reach_and_carry
from papac_net.model import ModelParams

P = ModelParams()
HOLDING_AT = (0.42, 0.197)  # m, table frame: where the arm stands holding the disc
NEAREST_TARGET = 0  # (0.6, 0.0836), layout.toml


def _carry(follow, seconds: float = 4.0, lift: bool = True):
    """(carry s or None, workspace brakes, bridge stops seen) with the node's ``follow``
    parameters; ``lift`` False: the bridge's joint targets on the table's plane."""
    bridge = BridgeConfig(require_human=False, **({} if lift else {"transit_lift_m": 0.0}))
    run = reach_and_carry(
        SimPanda, 0.0, NEAREST_TARGET, seconds=seconds, holding_at=HOLDING_AT,
        agent=dataclasses.replace(P.agent, follow=follow), bridge=bridge,
    )  # fmt: skip
    return run.carry_s, run.brakes, run.stops


def test_after_a_brake_and_go_the_model_keeps_close_to_the_arm_and_the_carry_ends(monkeypatch):
    follow = P.agent.follow
    assert 0.0 < follow.close_leash < follow.leash and follow.close_s > 0.0
    # The bridge's joint targets at the IK goal itself, as they were before the look-ahead.
    monkeypatch.setattr(joint_smoother, "LOOKAHEAD_S", 0.0)
    # Carried clear of the table, the arm brakes once and places the disc without the close leash.
    t_lift, brakes_lift, _ = _carry(dataclasses.replace(follow, close_leash=0.0))
    assert t_lift is not None and t_lift < 1.5 and brakes_lift <= 1, (t_lift, brakes_lift)
    # And on the table's plane, as before the lift.  Control: the same node without the
    # close leash brakes and goes for the whole time.
    t_off, brakes_off, _ = _carry(dataclasses.replace(follow, close_leash=0.0), lift=False)
    assert t_off is None and brakes_off >= 5, (t_off, brakes_off)
    # With it the arm, braked twice at the start, sets off close behind the model and
    # places the disc.
    t_on, brakes_on, stops_on = _carry(follow, lift=False)
    assert t_on is not None and t_on < 2.5, (t_on, brakes_on)
    assert 2 <= brakes_on <= 3 and stops_on <= 3, (stops_on, brakes_on)


def test_with_joint_targets_ahead_of_the_goal_the_carry_sets_off_without_a_brake():
    assert joint_smoother.LOOKAHEAD_S > 0.0
    follow = P.agent.follow
    # Without the close leash, which then has nothing to do: no brake, and the disc is
    # placed sooner than the close leash alone manages (1.4 s measured).
    t, brakes, stops = _carry(dataclasses.replace(follow, close_leash=0.0))
    assert t is not None and t < 1.2 and brakes == 0 and stops == 0, (t, brakes, stops)
    assert _carry(follow) == (t, brakes, stops)
