"""Joint targets carried clear of the table while the setpoint moves (the bridge's ``transit_lift_m``).

PAPAc slides the disc on the table.  Between joint targets ruckig's path bows off the
Cartesian line, so an arm following setpoints on the table's plane dips into it, and the
workspace guard brakes it when its stop point would end past the floor.  Through the
agent node's period, the real ``BridgeCore`` and the simulated arms, in one process
(``pace.reach_and_carry``), as in ``test_lookahead.py``.
"""

import bisect
import math

import pytest

from bridges.motion.bridge import BridgeConfig
from bridges.motion.drivers.sim_arm import SimArm
from bridges.motion.drivers.sim_panda import SimPanda
from bridges.motion.joint_smoother import JointSmoother
from bridges.motion.pace import reach_and_carry


def _z_at(path, t):
    times = [p[0] for p in path]
    return path[min(bisect.bisect_left(times, t), len(path) - 1)][3]


@pytest.mark.parametrize(
    "arm_cls, disc_y, target, flat_braked",
    [
        # Measured: 2 brakes and 1 cm into the table without the lift, reach and carry
        # 1.66 + 2.14 s; none with it, 1.2 mm deep, 1.48 + 1.99 s (Panda).  UR5e: 1.456 +
        # 2.072 s and 2.0 mm into the table, no brake (2 brakes and 2.58 s of carry before
        # the stop was phase-synchronised), against 1.48 + 2.056 s, on the table.
        (SimPanda, 0.2787, 0, True),
        (SimArm, 0.5573, 0, False),
    ],
)
def test_a_moving_arm_is_carried_clear_of_the_table_and_not_braked_at_its_floor(arm_cls, disc_y, target, flat_braked):
    lift = BridgeConfig().transit_lift_m
    assert lift > 0.0
    lifted = reach_and_carry(arm_cls, disc_y, target)
    flat = reach_and_carry(arm_cls, disc_y, target, bridge=BridgeConfig(require_human=False, transit_lift_m=0.0))
    figures = (lifted[:5], flat[:5])  # (the paths, too long to print)
    assert None not in lifted[:2] and None not in flat[:2], figures
    # What the lift is for: without it the arm dips into the table (and the Panda is braked there).
    assert flat.lowest_z_m < -0.0015 and flat.lowest_z_m < lifted.lowest_z_m - 0.001, figures
    assert lifted.brakes == 0 and lifted.lowest_z_m > -0.002, figures
    if flat_braked:
        assert flat.brakes >= 1 and flat.lowest_z_m < -0.005, figures
        assert lifted.reach_s + lifted.carry_s < flat.reach_s + flat.carry_s - 0.1, figures
    # Off the table by no more than the lift, and on it where the disc is picked and placed.
    assert max(p[3] for p in lifted.path) <= lift + 0.006, figures
    end = lifted.reach_s + lifted.carry_s
    assert _z_at(lifted.path, lifted.reach_s) < 0.008 and _z_at(lifted.path, end) < 0.008, figures


@pytest.mark.parametrize("lift", [(-0.01, 0.02), (0.01, math.nan), (0.01,)])
def test_a_bad_lift_is_refused(lift):
    with pytest.raises(ValueError, match="lift"):
        JointSmoother(SimArm("A"), lift=lift)
