"""Keyframes of the generated G1 MJCF, computed with MuJoCo's kinematics (:mod:`dbfc_gym.model.g1_mjcf`):
``stand`` (knees bent, feet flat at hip width, COM above the middle of the soles, soles at z = 0) and
``hold`` (``stand`` with both hands in front of the pelvis, as if holding a bucket)."""

from __future__ import annotations

import mujoco
import numpy as np

SIDES = {"l": "left", "r": "right"}
STAND_KNEE = 0.35
"""Knee flexion of ``stand`` [rad]."""
STAND_ARMS = {"shoulder_pitch": 0.2, "shoulder_roll": 0.2, "shoulder_yaw": 0.0, "elbow": 1.28}
"""Arms of ``stand`` (the source's ``home`` arms; roll mirrored): hanging by the sides. The G1's
elbow is 0 with the forearm horizontal, so 1.28 rad is 0.29 rad short of a straight arm."""
HOLD_HANDS = (0.30, 0.175, 0.80)
"""``hold``: hand sites this far ahead of the pelvis, this far left/right, this high [m]."""
HOLD_IK_JOINTS = ("shoulder_pitch", "shoulder_roll", "elbow")


def _joint_qpos(model: mujoco.MjModel, name: str) -> int:
    return int(model.jnt_qposadr[model.joint(name).id])


def _forward(model: mujoco.MjModel, data: mujoco.MjData, qpos: np.ndarray) -> None:
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)


def _sole_positions(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    return np.array([data.site(f"{s}_sole").xpos for s in SIDES])


def _arm_pose(model: mujoco.MjModel, qpos: np.ndarray, arms: dict[str, float]) -> None:
    for short, side in SIDES.items():
        mirror = 1.0 if short == "l" else -1.0
        for joint, value in arms.items():
            sign = mirror if joint in ("shoulder_roll", "shoulder_yaw") else 1.0
            qpos[_joint_qpos(model, f"{side}_{joint}_joint")] = sign * value


def _leg_pose(model: mujoco.MjModel, qpos: np.ndarray, hip_pitch: float, knee: float) -> None:
    """Sagittal leg pose with the foot parallel to the pelvis: the source's fixed -/+10° pitch
    offsets of the thigh and shank cancel, so flat feet need hip + knee + ankle pitch = 0."""
    for side in SIDES.values():
        qpos[_joint_qpos(model, f"{side}_hip_pitch_joint")] = hip_pitch
        qpos[_joint_qpos(model, f"{side}_knee_joint")] = knee
        qpos[_joint_qpos(model, f"{side}_ankle_pitch_joint")] = -(hip_pitch + knee)


def _on_floor(model: mujoco.MjModel, data: mujoco.MjData, qpos: np.ndarray) -> np.ndarray:
    """``qpos`` with the pelvis height that puts the soles at z = 0, rounded to the 6 decimals the
    MJCF writer keeps (the file then reproduces the soles' height to 5e-7 m)."""
    qpos = qpos.copy()
    qpos[2] = 0.0
    _forward(model, data, qpos)
    qpos[2] = round(-float(np.mean(_sole_positions(model, data)[:, 2])), 6)
    return qpos


def stand_pose(model: mujoco.MjModel) -> np.ndarray:
    """``stand``: the hip pitch (4 decimals) that puts the COM above the middle of the soles."""
    data = mujoco.MjData(model)
    qpos = np.zeros(model.nq)
    qpos[3] = 1.0
    _arm_pose(model, qpos, STAND_ARMS)

    def com_ahead_of_soles(hip: float) -> float:
        _leg_pose(model, qpos, hip, STAND_KNEE)
        _forward(model, data, qpos)
        return float(data.subtree_com[0][0] - np.mean(_sole_positions(model, data)[:, 0]))

    lo, hi = -0.8, 0.4  # hip flexion (negative) moves the pelvis, hence the COM, back over the feet
    if not com_ahead_of_soles(lo) < 0.0 < com_ahead_of_soles(hi):
        raise RuntimeError("the stand hip pitch is not bracketed")
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if com_ahead_of_soles(mid) < 0.0 else (lo, mid)
    _leg_pose(model, qpos, round(0.5 * (lo + hi), 4), STAND_KNEE)
    return _on_floor(model, data, qpos)


def hold_pose(model: mujoco.MjModel, stand: np.ndarray) -> np.ndarray:
    """``hold``: ``stand`` with shoulder pitch/roll and elbow (4 decimals) from damped least squares
    on each hand site's position; shoulder yaw and wrists stay at zero."""
    data = mujoco.MjData(model)
    qpos = stand.copy()
    ahead, half_apart, height = HOLD_HANDS
    jacp = np.zeros((3, model.nv))
    for short, side in SIDES.items():
        site = model.site(f"{short}_hand").id
        target = np.array([stand[0] + ahead, (1.0 if short == "l" else -1.0) * half_apart, height])
        joints = [model.joint(f"{side}_{j}_joint").id for j in HOLD_IK_JOINTS]
        qadr = model.jnt_qposadr[joints]
        dofs = model.jnt_dofadr[joints]
        for _ in range(200):
            _forward(model, data, qpos)
            error = target - data.site_xpos[site]
            error *= min(1.0, 0.05 / max(float(np.linalg.norm(error)), 1e-12))  # 5 cm steps: stays linear
            mujoco.mj_jacSite(model, data, jacp, None, site)
            J = jacp[:, dofs]
            step = J.T @ np.linalg.solve(J @ J.T + 1e-4 * np.eye(3), error)
            qpos[qadr] = np.clip(qpos[qadr] + step, model.jnt_range[joints, 0], model.jnt_range[joints, 1])
        qpos[qadr] = np.round(qpos[qadr], 4)
    return qpos
