"""The stride an instruction carries: each stance foot sweeps back under the body at the commanded velocity.

The lift alone (core.gaits) says when each foot is in the air, not where it lands, so a policy first has to
learn to push forward (the lift-only trot walked backwards, vx −0.2 m/s under a 0.5 m/s command, before
learning). With a stride, the feedforward already moves every stance foot against the commanded body
velocity, v + ω × r, and swings it back through the air: the instruction carries the speed and heading
as seed 000's carries the gait, and the policy learns the correction.
"""

from __future__ import annotations

import mujoco
import numpy as np

from ..robots import RobotCfg


def stride_profile(phase: np.ndarray, duty: np.ndarray) -> np.ndarray:
    """Foot offset (N, legs) along the stride, as a fraction of its length: from +½ to −½ at a constant
    rate through stance (φ < duty), back by a half cosine through swing; 0 for a gait without swing."""
    duty = np.asarray(duty, dtype=np.float32).reshape(-1, 1)
    swing = duty < 1.0
    s_stance = phase / np.maximum(duty, 1e-6)
    s_swing = np.clip((phase - duty) / np.maximum(1.0 - duty, 1e-6), 0.0, 1.0)
    x = np.where(phase < duty, 0.5 - s_stance, -0.5 + 0.5 * (1.0 - np.cos(np.pi * s_swing)))
    return np.where(swing, x, 0.0).astype(np.float32)


class StrideMap:
    """From each foot's planar offset under the trunk to joint offsets, linearised at the default pose.

    `joints` (2·legs, joints): a_stride = [dx_legs, dy_legs] @ joints, through each leg's Jacobian's
    pseudo-inverse (exact for a 3-joint leg). `feet` (legs, 2): the feet under the trunk at that pose [m].
    """

    def __init__(self, model: mujoco.MjModel, robot: RobotCfg, qpos0: np.ndarray, foot_sites: list[int]):
        d = mujoco.MjData(model)
        d.qpos[:] = qpos0
        d.qpos[3:7] = (1, 0, 0, 0)  # a level trunk: world axes are the trunk's
        qadr, dofs = robot.joint_addresses(model)  # the leg joints, in the policy's joint order
        d.qpos[qadr] = robot.default_pose
        mujoco.mj_kinematics(model, d)
        mujoco.mj_comPos(model, d)
        trunk = model.jnt_bodyid[0]
        legs, nj = robot.num_feet, robot.num_joints
        self.feet = (d.site_xpos[foot_sites] - d.xpos[trunk])[:, :2].astype(np.float32)
        self.joints = np.zeros((2 * legs, nj), np.float32)
        owner = np.asarray(robot.leg_of_joint)
        jacp = np.zeros((3, model.nv))
        for leg, site in enumerate(foot_sites):
            mujoco.mj_jacSite(model, d, jacp, None, site)
            cols = np.flatnonzero(owner == leg)
            inv = np.linalg.pinv(jacp[:, dofs[cols]])  # (k, 3): joint offsets per metre of foot motion
            self.joints[leg, cols] = inv[:, 0]
            self.joints[legs + leg, cols] = inv[:, 1]

    def foot_offsets(
        self, phase: np.ndarray, duty: np.ndarray, period: np.ndarray, cmd: np.ndarray, gain: np.ndarray
    ) -> np.ndarray:
        """Each foot's planar offset (N, legs, 2) [m] along its stride for velocity commands `cmd` (N, 3: vx,
        vy, yaw rate, body frame) at each world's gait `period` [s] and `duty`; `gain` (N,) scales it."""
        x, y = self.feet[:, 0], self.feet[:, 1]
        vx, vy, wz = cmd[:, 0:1], cmd[:, 1:2], cmd[:, 2:3]
        stance_s = (np.asarray(period).reshape(-1, 1) * np.asarray(duty).reshape(-1, 1)) * gain.reshape(-1, 1)
        # a stance foot moves under the body at −(v + ω × r): its stride is that speed times stance time
        length_x = (vx - wz * y) * stance_s
        length_y = (vy + wz * x) * stance_s
        p = stride_profile(phase, duty)
        return np.stack([p * length_x, p * length_y], axis=2).astype(np.float32)

    def offsets(self, feet: np.ndarray) -> np.ndarray:
        """Joint offsets (N, joints) [rad] that move the feet by `feet` (N, legs, 2) [m]."""
        return (np.concatenate([feet[:, :, 0], feet[:, :, 1]], axis=1) @ self.joints).astype(np.float32)
