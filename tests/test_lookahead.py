"""Joint targets a moment ahead of the IK goal (``joint_smoother.LOOKAHEAD_S``).

PAPAc reaches from its resting point for the disc and carries it to a target, through
the agent node's period (``AgentLoop``), the real ``BridgeCore`` and both simulated arms
(MuJoCo, ruckig over the joints), in one process (``pace.reach_and_carry``).  Without
the look-ahead, a joint that has nearly reached a goal that moves on waits for the
slowest joint (ruckig's time synchronisation), and the arm stalls on the way.
"""

import pytest

from bridges.motion import joint_smoother
from bridges.motion.drivers.sim_arm import SimArm
from bridges.motion.drivers.sim_panda import SimPanda
from bridges.motion.pace import reach_and_carry


@pytest.mark.parametrize(
    "arm_cls, disc_y, target, gain",
    [
        # Measured: reach 1.82 -> 1.51 s, carry 2.06 -> 2.06 s (UR5e); 1.87 -> 1.81 s and
        # 2.77 -> 2.69 s (Panda, whose joint 1 is at its speed limit much of the way).
        (SimArm, 0.418, 2, 0.2),
        (SimPanda, 0.5573, 4, 0.04),
    ],
)
def test_joint_targets_ahead_of_the_goal_keep_the_arm_going(monkeypatch, arm_cls, disc_y, target, gain):
    ahead = reach_and_carry(arm_cls, disc_y, target)
    monkeypatch.setattr(joint_smoother, "LOOKAHEAD_S", 0.0)
    at_goal = reach_and_carry(arm_cls, disc_y, target)
    figures = (ahead[:5], at_goal[:5])  # (the paths, too long to print)
    assert None not in ahead[:2] and None not in at_goal[:2], figures
    assert ahead.reach_s < at_goal.reach_s - gain, figures
    assert ahead.carry_s < at_goal.carry_s + 0.02, figures
    # And no nearer the table's plane's wrong side, nor more braked by the workspace guard.
    assert ahead.brakes <= at_goal.brakes and ahead.lowest_z_m > -0.015, figures
