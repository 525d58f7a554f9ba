"""What the simulated MuJoCo arms share: the joint-space capability of the driver interface.

A subclass sets ``model``, ``data`` (the simulation), ``_tcp`` (the tool-point site id),
``name``, ``joint_limits`` and ``_running``, then calls :meth:`_init_joint_space`.  The
servo is each joint's PD actuator (MuJoCo ``general``, force = kp (ctrl - q) - kv qdot,
gravity compensated by ``gravcomp``); :meth:`command_joints` folds the joint trajectory's
velocity and a computed-torque acceleration feed-forward into ``ctrl``:

    ctrl = q_ref + (kv / kp) qd_ref + tau_ff / kp,   tau_ff = M(q) qdd_ref + c(q, qd)

which makes the actuator force kp (q_ref - q) + kv (qd_ref - qd) + tau_ff: the robot
controller's PD loop with velocity and inverse-dynamics feed-forward.  M and c (Coriolis
and centrifugal forces, MuJoCo's bias force less gravity, which gravcomp already cancels)
come from the simulation's last step.  Kinematics (``fk``, ``fk_jacobian``) run on a
second MjData of the same model, so they never disturb the simulation.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import numpy as np

from bridges.motion.drivers.base import DriverError, JointLimits, Vec3


class MujocoJointArm:
    """Mix-in: ``joints``, ``fk``, ``fk_jacobian``, ``command_joints`` for a MuJoCo arm."""

    model: mujoco.MjModel
    data: mujoco.MjData
    name: str
    joint_limits: JointLimits
    joint_names: tuple[str, ...]
    _tcp: int
    _running: bool

    def _init_joint_space(self) -> None:
        m = self.model
        self.joint_names = tuple(m.joint(i).name for i in range(m.njnt))
        self._kin = mujoco.MjData(m)
        self._kin_qpos = self._kin.qpos
        self._kin_tcp = self._kin.site_xpos[self._tcp]
        self._kp = m.actuator_gainprm[:, 0].copy()
        self._kv_over_kp = -m.actuator_biasprm[:, 2] / self._kp
        self._tau = np.zeros(m.nv)
        self._nj = m.njnt

    def joints(self) -> tuple[float, ...]:
        """Simulated joint positions (rad)."""
        return tuple(self.data.qpos.tolist())

    def fk(self, q: Sequence[float]) -> Vec3:
        """Tool point (m, table frame) at joint positions ``q`` (rad)."""
        self._kin_qpos[:] = q
        mujoco.mj_kinematics(self.model, self._kin)
        x = self._kin_tcp.tolist()  # a view of the site's position: no lookup per call
        return (x[0], x[1], x[2])

    def fk_jacobian(self, q: Sequence[float]) -> tuple[Vec3, tuple[tuple[float, ...], ...]]:
        """Tool point (m) and position Jacobian (3 rows of m/rad) at ``q``: column i is axis_i x (p - anchor_i)."""
        k = self._kin
        k.qpos[:] = q
        mujoco.mj_kinematics(self.model, k)
        x = k.site_xpos[self._tcp]
        jac = np.cross(k.xaxis, x - k.xanchor).T
        return (float(x[0]), float(x[1]), float(x[2])), tuple(tuple(r) for r in jac.tolist())

    def command_joints(self, q: Sequence[float], qd: Sequence[float], qdd: Sequence[float]) -> None:
        """One period's joint setpoint (rad, rad/s, rad/s^2): servo with feed-forward, then one physics step.

        ``ValueError`` (state untouched) for a malformed setpoint; ``DriverError`` if not started.
        """
        n = self._nj
        vals = []
        for label, x in (("q", q), ("qd", qd), ("qdd", qdd)):
            if len(x) != n:
                raise ValueError(f"{label} must be {n} numbers, got {len(x)}")
            v = [float(e) for e in x]
            if not all(math.isfinite(e) for e in v):
                raise ValueError(f"{label} must be finite, got {v!r}")
            vals.append(v)
        if not self._running:
            raise DriverError(f"{self.name}: command before start() or after stop()")
        q_ref, qd_ref, qdd_ref = (np.asarray(v) for v in vals)
        m, d = self.model, self.data
        mujoco.mj_mulM(m, d, self._tau, qdd_ref)
        self._tau += d.qfrc_bias - d.qfrc_gravcomp
        d.ctrl[:] = q_ref + self._kv_over_kp * qd_ref + self._tau / self._kp
        self._joint_commanded(vals[0], vals[1])
        mujoco.mj_step(m, d)

    def _joint_commanded(self, q: list[float], qd: list[float]) -> None:
        """Hook: a subclass keeps its own joint reference in step with the joint commands."""
