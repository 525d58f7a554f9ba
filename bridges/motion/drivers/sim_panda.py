"""A simulated 7-DoF arm (Franka Emika Panda kinematics, MuJoCo) behind the ``Driver`` interface.

Same interface and control period as ``SimArm`` (sim_arm.py): both are ``TableArm``s, whose per-period joint
reference follower, servo feed-forward and physics step it shares; what differs is the
model (sim_panda.xml), the mount, the limits and the inverse kinematics.

Inverse kinematics, closed form: the seventh joint's redundancy is fixed by holding
joints 3 and 5 at 0.  The arm is then a pan joint (joint 1) and a planar chain in the
vertical plane at bearing q1: joint 2 (shoulder), joint 4 (elbow), joint 6 (wrist), with
Franka's offsets making the effective links shoulder->elbow hypot(d3, a4) = 0.3266 m and
elbow->wrist hypot(d5, a5) = 0.3927 m.  Tool down is q6 = q2 - q4 (a plane angle sum),
which puts the flange and tool point a7 = 0.088 m out from the wrist centre and
0.107 m + tool length below it.  The wrist centre is placed by the law of cosines, in
the one elbow branch joint 4's range allows (elbow up).  Joint 7 (tool yaw) is held at
``Q7``.  Tool down is linear in q (q3 = q5 = 0, q6 = q2 - q4, q7 constant), so the
follower's joint-space steps keep it.

Best effort: a setpoint is clamped to the workspace box (sim_arm.WORKSPACE); one closer
than ``KEEP_OUT_RADIUS`` to the base's vertical axis is pushed out radially (the elbow
cannot fold tighter than joint 4's limit); one beyond reach is pulled in along the
wrist-centre ray until the elbow is ``ELBOW_MIN`` from straight; a bearing outside joint
1's range is clamped to it.  Frame throughout: the table frame, which is also the MuJoCo
world frame.  Figures: docs/drivers.md.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Literal

import numpy as np

from bridges.motion.drivers.base import JointLimits
from bridges.motion.drivers.sim_arm import NORMAL_SHARE, TABLE_WIDTH, WORKSPACE, TableArm
from papac_net.model.keepout import KeepOut

MODEL_PATH = Path(__file__).with_name("sim_panda.xml")

# Franka Emika Panda, modified (Craig) DH (m); sim_panda.xml encodes the same table.
D1, D3, A4, A5, D5, A7, D_FLANGE = 0.333, 0.316, 0.0825, -0.0825, 0.384, 0.088, 0.107

BASE_POSE_A: tuple[float, float, float] = (-0.04, 0.53, -math.pi / 2)
"""Default mount of the base on side A: x (m), y (m), yaw (rad), table frame.

Upright on the table top, between the resting region (below it in y) and PAPAc's pass
cluster (0.33, 0.53) (to its right), at least 0.30 m from both, while the farthest disc
and target stay 0.77 m away (the reach tool-down is 0.79-0.81 m).  The yaw makes the
arm face side A's edge (-y) at q1 = 0, which leaves joint 1's unreachable bearings
(beyond +-166 deg) pointing at side B's edge, away from every side-A task point.
docs/drivers.md has the reach figures.
"""
Q7 = math.pi / 4
"""Joint 7 (rad), held: Franka's ready pose value, mid-range (its range is +-2.8973)."""
JOINT_SPEED_LIMIT = np.array([2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61])
"""Joint-speed limits (rad/s), Panda data sheet (qdot max)."""
JOINT_ACCEL_LIMIT = np.array([15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0])
"""Joint-acceleration limits (rad/s^2), Panda data sheet (qddot max): the braking limits."""
JOINT_JERK_LIMIT = np.array([7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0])
"""Joint-jerk limits (rad/s^3), Panda data sheet (dddot q max): the braking limits."""
KEEP_OUT_RADIUS = 0.27
"""Setpoints closer than this (m) to the base's vertical axis are pushed out to it.

With q3 = q5 = 0 and the tool down, joint 4's folding limit keeps the tool point at
least 0.244 m from the axis on the table top and 0.289 m where the wrist centre passes
the shoulder's height (z = 0.126 m); closer setpoints end at the folding limit (less
``ELBOW_MARGIN``) on their bearing.
"""
KEEP_OUT_REPORTED = 0.30
"""Radius (m) of the keep-out the driver reports for the agent to steer round (``keep_out``):
the folding limit (with ``ELBOW_MARGIN``) at its widest, 0.292 m, plus 8 mm.  The nearest
task points (resting region, pass cluster) are 0.31 m from the axis."""
ELBOW_MIN = 0.15
"""Smallest elbow bend (rad, from straight) the IK asks for, away from the singularity."""
ELBOW_MARGIN = 0.01
"""The IK keeps joint 4 this far (rad) from its folding limit, beyond the limit margin."""

_LIMIT_MARGIN = 1e-3  # rad: the reference stays this far inside the joint limits
_L1, _L2 = math.hypot(D3, A4), math.hypot(D5, A5)  # effective shoulder->elbow, elbow->wrist
_B1, _B2 = math.atan2(A4, D3), math.atan2(-A5, D5)  # their angles to the link axes
_Q4_MAX = -0.0698  # joint 4 range (rad), data sheet
_Q4_MIN = -3.0718
_BEND_MAX = -(_Q4_MIN + _LIMIT_MARGIN + ELBOW_MARGIN) - _B1 - _B2  # largest elbow bend asked for
_D_MAX = math.sqrt(_L1**2 + _L2**2 + 2 * _L1 * _L2 * math.cos(ELBOW_MIN))
_D_MIN = math.sqrt(_L1**2 + _L2**2 + 2 * _L1 * _L2 * math.cos(_BEND_MAX))


def default_base_pose(side: Literal["A", "B"]) -> tuple[float, float, float]:
    """Default (x m, y m, yaw rad) of the Panda's base for ``side``; B mirrors A."""
    x, y, yaw = BASE_POSE_A
    if side == "A":
        return (x, y, yaw)
    if side == "B":
        return (x, TABLE_WIDTH - y, -yaw)
    raise ValueError(f"side: expected 'A' or 'B', got {side!r}")


def panda_joint_limits(lower: Sequence[float], upper: Sequence[float], tool_length: float) -> JointLimits:
    """The Panda's joint limits for the bridge's joint-space smoothing (rad, rad/s, rad/s^2, rad/s^3).

    Speed, braking acceleration and braking jerk: Franka's data sheet; normal limits
    ``NORMAL_SHARE`` of the braking ones.  Reach (m, per joint, a bound on the distance
    from its axis to the tool point): the link lengths beyond the joint summed.
    """
    wrist = A7 + D_FLANGE + tool_length  # beyond the wrist centre (joints 5 and 6 pass through it)
    beyond4 = abs(A5) + D5 + wrist
    beyond3 = A4 + beyond4
    beyond1 = D3 + beyond3
    reach = [beyond1, beyond1, beyond3, beyond4, wrist, wrist, 0.01]  # joint 7: the tool is on its axis
    return JointLimits(
        lower=tuple(float(x) + _LIMIT_MARGIN for x in lower),
        upper=tuple(float(x) - _LIMIT_MARGIN for x in upper),
        max_velocity=tuple(JOINT_SPEED_LIMIT.tolist()),
        max_acceleration=tuple((NORMAL_SHARE * JOINT_ACCEL_LIMIT).tolist()),
        max_jerk=tuple((NORMAL_SHARE * JOINT_JERK_LIMIT).tolist()),
        brake_acceleration=tuple(JOINT_ACCEL_LIMIT.tolist()),
        brake_jerk=tuple(JOINT_JERK_LIMIT.tolist()),
        reach=tuple(reach),
    )


class SimPanda(TableArm):
    """Simulated Panda-like 7-DoF arm on the table, following Cartesian tool-point
    setpoints (``command``) or the bridge's joint trajectory (``command_joints``).

    Parameters as ``TableArm`` (bridges/motion/drivers/sim_arm.py).
    """

    arm = "panda"
    name_prefix = "sim_panda"
    model_path = MODEL_PATH
    joint_speed_limit = JOINT_SPEED_LIMIT
    joint_accel_limit = JOINT_ACCEL_LIMIT

    def _default_base_pose(self, side: str) -> tuple[float, float, float]:
        return default_base_pose(side)  # type: ignore[arg-type]

    def _keep_out_zone(self, bx: float, by: float, yaw: float) -> KeepOut:
        # Go round the base on the side the arm faces: the tail points behind it (base
        # frame -x), where joint 1's range ends.
        return KeepOut(bx, by, KEEP_OUT_REPORTED, -math.cos(yaw), -math.sin(yaw))

    def _wrist_height(self, tool_length: float) -> float:
        return tool_length + D_FLANGE - D1  # wrist centre height over the shoulder, less z

    def _limits(self, lower: Sequence[float], upper: Sequence[float], tool_length: float) -> JointLimits:
        return panda_joint_limits(lower, upper, tool_length)

    def _goal(self, target: Sequence[float], near: list[float]) -> list[float]:
        """Joint positions putting the tool point at ``target`` (table frame), tool down.

        Joint 1 turns the arm's plane to the setpoint's bearing (the turn nearest
        ``near``, within its range); in that plane the wrist centre sits a7 back toward
        the axis and 0.107 m + tool length above the tool point; the shoulder-elbow-wrist
        triangle (effective links ``_L1``, ``_L2``) gives joints 2 and 4, elbow up;
        q6 = q2 - q4 points the tool down.
        """
        (xlo, xhi), (ylo, yhi), (zlo, zhi) = WORKSPACE
        x = min(max(target[0], xlo), xhi) - self.base_pose[0]
        y = min(max(target[1], ylo), yhi) - self.base_pose[1]
        z = min(max(target[2], zlo), zhi)
        c, s = self._cos, self._sin
        xb, yb = c * x + s * y, c * y - s * x  # into the base frame (yaw only)

        rho = math.hypot(xb, yb)
        if rho > 1e-9:
            q1 = math.atan2(yb, xb)
            q1 = near[0] + math.remainder(q1 - near[0], 2.0 * math.pi)
        else:
            q1 = near[0]
        q1 = min(max(q1, self._lo[0]), self._hi[0])
        rho = max(rho, KEEP_OUT_RADIUS)

        # Wrist centre relative to joint 2, in the plane: u outward, w up.
        pu, pw = rho - A7, z + self._wrist_up
        dist = math.hypot(pu, pw)
        if not _D_MIN <= dist <= _D_MAX:
            k = min(max(dist, _D_MIN), _D_MAX) / max(dist, 1e-12)
            pu, pw, dist = pu * k, pw * k, dist * k
        cb = (dist * dist - _L1 * _L1 - _L2 * _L2) / (2.0 * _L1 * _L2)
        bend = math.acos(min(max(cb, -1.0), 1.0))  # elbow bend from straight, > 0: elbow up
        # Angles from the vertical toward u: the shoulder->elbow line at q2 + _B1, the
        # elbow->wrist line at q2 - q4 - _B2 = that + bend.
        a = math.atan2(pu, pw) - math.atan2(_L2 * math.sin(bend), _L1 + _L2 * math.cos(bend))
        q2 = a - _B1
        q4 = -bend - _B1 - _B2
        goal = [q1, q2, 0.0, q4, 0.0, q2 - q4, Q7]
        lo, hi = self._lo, self._hi
        return [min(max(g, lo[i]), hi[i]) for i, g in enumerate(goal)]
