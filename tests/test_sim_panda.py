"""The Panda-like 7-DoF MJCF model (sim_panda.xml): joints, data-sheet limits, kinematics.

The forward kinematics is recomputed here with numpy from Franka's published modified
(Craig) DH table, independently of the MJCF's body layout.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from bridges.motion.drivers.sim_arm import MODEL_PATH as UR_MODEL_PATH

MODEL_PATH = UR_MODEL_PATH.with_name("sim_panda.xml")

# Franka Emika Panda, modified DH (a_{i-1}, d_i, alpha_{i-1}), Franka's published table;
# the last row is the flange (no joint).
PANDA_MDH = [
    (0.0, 0.333, 0.0),
    (0.0, 0.0, -math.pi / 2),
    (0.0, 0.316, math.pi / 2),
    (0.0825, 0.0, math.pi / 2),
    (-0.0825, 0.384, -math.pi / 2),
    (0.0, 0.0, math.pi / 2),
    (0.088, 0.0, math.pi / 2),
]
FLANGE_D = 0.107
# Data sheet: joint position range (rad) and torque limits (N m).
Q_MIN = [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973]
Q_MAX = [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973]
TORQUE = [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]


def mdh_flange(q: np.ndarray) -> np.ndarray:
    """4x4 flange pose in the base frame: Rx(alpha) Tx(a) Rz(theta) Tz(d) per joint, then Tz(0.107)."""
    t = np.eye(4)
    for (a, d, alpha), theta in [*zip(PANDA_MDH, q), ((0.0, FLANGE_D, 0.0), 0.0)]:
        ca, sa, ct, st = math.cos(alpha), math.sin(alpha), math.cos(theta), math.sin(theta)
        t = t @ np.array(
            [
                [ct, -st, 0.0, a],
                [st * ca, ct * ca, -sa, -sa * d],
                [st * sa, ct * sa, ca, ca * d],
                [0.0, 0.0, 0.0, 1.0],
            ]
        )
    return t


def test_model_has_seven_hinges_with_panda_data_sheet_limits() -> None:
    m = mujoco.MjModel.from_xml_path(str(MODEL_PATH))
    assert m.njnt == m.nu == 7
    assert all(m.jnt_type[i] == mujoco.mjtJoint.mjJNT_HINGE for i in range(7))
    assert np.allclose(m.jnt_range[:, 0], Q_MIN) and np.allclose(m.jnt_range[:, 1], Q_MAX)
    assert np.allclose(m.actuator_forcerange[:, 1], TORQUE)
    assert np.allclose(m.actuator_forcerange[:, 0], -np.array(TORQUE))


def test_mjcf_forward_kinematics_matches_franka_modified_dh() -> None:
    m = mujoco.MjModel.from_xml_path(str(MODEL_PATH))
    d = mujoco.MjData(m)
    flange = m.site("flange").id
    rng = np.random.default_rng(7)
    configs = [np.zeros(7), np.array([0, -math.pi / 4, 0, -3 * math.pi / 4, 0, math.pi / 2, math.pi / 4])]
    configs += [rng.uniform(m.jnt_range[:, 0], m.jnt_range[:, 1]) for _ in range(30)]
    for q in configs:
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        ref = mdh_flange(q)
        assert np.allclose(d.site_xpos[flange], ref[:3, 3], atol=1e-9), q
        assert np.allclose(d.site_xmat[flange].reshape(3, 3), ref[:3, :3], atol=1e-9), q
    # Franka's ready pose puts the flange 0.307 m out and 0.590 m up, pointing straight down
    # (its hand's tool point, 0.1034 m further, is the familiar 0.487 m).
    d.qpos[:] = configs[1]
    mujoco.mj_kinematics(m, d)
    assert np.allclose(d.site_xpos[flange], (0.3069, 0.0, 0.5903), atol=5e-4)
    assert np.allclose(d.site_xmat[flange].reshape(3, 3)[:, 2], (0, 0, -1), atol=1e-9)


@pytest.mark.parametrize(("row", "field", "delta"), [(2, 1, 1e-3), (4, 1, -1e-3), (6, 0, 1e-3), (4, 0, 1e-3)])
def test_the_dh_check_catches_a_millimetre(row: int, field: int, delta: float) -> None:
    """The comparison above is sensitive: a reference table 1 mm off in d3, d5, a7 or a5
    no longer matches the MJCF at a generic configuration."""
    m = mujoco.MjModel.from_xml_path(str(MODEL_PATH))
    d = mujoco.MjData(m)
    q = np.array([0.3, -0.5, 0.4, -2.0, 0.2, 1.8, 0.5])
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    saved = PANDA_MDH[row]
    changed = list(saved)
    changed[field] += delta
    PANDA_MDH[row] = tuple(changed)
    try:
        assert not np.allclose(d.site_xpos[m.site("flange").id], mdh_flange(q)[:3, 3], atol=1e-4)
    finally:
        PANDA_MDH[row] = saved
