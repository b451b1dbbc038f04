"""Imitation-learning baselines (IML): the reference, its mimic reward, and the BC curriculum's demonstration and terms.

Two ways to learn from the same oscillator that instruction learning (INL) feeds forward:
- **mimic** (seed 000, "Mimic reward for trajectory tracking"): a full joint action space, rewarded for
  tracking the reference q̂ = q0 + a_ff(φ) in joint position and velocity, feet and root (DeepMimic's kernels);
- **BC curriculum** (seed 001): behaviour cloning of a harmonic oscillator x(t) = A cos(ωt) on the swing
  joint (the thigh, the seed's "shoulder") alone, plus PPO on the rewards inclusion, height, walking and
  looking direction and speed punishment.

Every term is a plain function of the task state, like those in `rewards.py`, returning (N,) before
weight and dt.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import mujoco
import numpy as np
import torch

if TYPE_CHECKING:
    from ..robots import RobotCfg
    from .state import TaskState

LIFT_GRID = np.linspace(0.0, 1.5, 31, dtype=np.float32)
"""swing-joint flexions [rad] at which the reference feet are tabulated (4× the nominal amplitude is 1.4)"""


# -- the reference motion ---------------------------------------------------------------------------
def reference_feet_table(
    model: mujoco.MjModel, robot: RobotCfg, qpos0: np.ndarray, foot_sites: list[int]
) -> np.ndarray:
    """Foot positions in the trunk frame (len(LIFT_GRID), feet, 3) when every leg is lifted by each grid value.

    A leg's reference foot depends only on its own lift, so one forward-kinematics pass per grid value
    serves all worlds.
    """
    d = mujoco.MjData(model)
    trunk = model.jnt_bodyid[0]
    dirs = np.asarray(robot.joint_dirs, np.float32)
    q0 = np.asarray(robot.default_pose, np.float32)
    table = np.zeros((LIFT_GRID.size, robot.num_feet, 3), np.float32)
    qadr, _ = robot.joint_addresses(model)
    for k, lift in enumerate(LIFT_GRID):
        d.qpos[:] = qpos0
        d.qpos[:7] = (0, 0, 0, 1, 0, 0, 0)
        d.qpos[qadr] = q0 + dirs * lift
        mujoco.mj_kinematics(model, d)
        table[k] = d.site_xpos[foot_sites] - d.xpos[trunk]
    return table


def reference_feet(table: np.ndarray, lift: np.ndarray, stride: np.ndarray | None = None) -> np.ndarray:
    """Reference foot positions (N, feet, 3) in the trunk frame, from each leg's current reference lift, moved
    along the reference stride (N, feet, 2) [m] when the instruction carries one."""
    x = np.clip(lift, LIFT_GRID[0], LIFT_GRID[-1])
    i = np.clip(np.searchsorted(LIFT_GRID, x) - 1, 0, LIFT_GRID.size - 2)
    t = ((x - LIFT_GRID[i]) / (LIFT_GRID[i + 1] - LIFT_GRID[i]))[..., None]
    legs = np.arange(lift.shape[1])[None, :]
    feet = (1 - t) * table[i, legs] + t * table[i + 1, legs]
    if stride is not None:
        feet[..., :2] += stride
    return feet


def feet_in_trunk(site_xpos: np.ndarray, trunk_pos: np.ndarray, trunk_mat: np.ndarray) -> np.ndarray:
    """Foot positions (N, feet, 3) in the trunk frame, from world sites (N, feet, 3) and the trunk's pose."""
    pos = site_xpos - trunk_pos[:, None, :]
    return np.einsum("nfi,nij->nfj", pos, trunk_mat.reshape(-1, 3, 3)).astype(np.float32)


# -- mimic reward (seed 000; the weights are RewardCfg weights) --------------------------------------
def mimic_joint_pos(s: TaskState) -> np.ndarray:
    return np.exp(-5.0 * np.sum(np.square(s.q0 + s.a_ff - s.q), axis=1))


def mimic_joint_vel(s: TaskState) -> np.ndarray:
    dq_ref = (s.a_ff - s.last_a_ff) / s.dt
    return np.exp(-0.1 * np.sum(np.square(dq_ref - s.dq), axis=1))


def mimic_end_effector(s: TaskState) -> np.ndarray:
    err = np.sum(np.square(s.ref_feet_trunk - s.feet_trunk), axis=(1, 2))
    return np.exp(-40.0 * err)


def mimic_root_pose(s: TaskState) -> np.ndarray:
    """Root height at its nominal value and the trunk level (roll and pitch through projected gravity)."""
    h_err = np.square(s.base_height - s.height)
    return np.exp(-20.0 * h_err - 10.0 * np.sum(np.square(s.projected_gravity[:, :2]), axis=1))


def mimic_root_vel(s: TaskState) -> np.ndarray:
    """The root's reference velocity is the command: (vx, vy, 0) and yaw rate (0, 0, ω)."""
    n = s.num_envs
    v_ref = np.concatenate([s.cmd[:, :2], np.zeros((n, 1), np.float32)], axis=1)
    w_ref = np.zeros((n, 3), np.float32)
    w_ref[:, 2] = s.cmd[:, 2]
    v_err = np.sum(np.square(v_ref - s.base_lin_vel), axis=1)
    w_err = np.sum(np.square(w_ref - s.base_ang_vel), axis=1)
    return np.exp(-2.0 * v_err - 0.2 * w_err)


READS_FEET = {"mimic_end_effector"}
"""the terms that read `TaskState.feet_trunk` and `ref_feet_trunk` (the env computes them only for these)"""

MIMIC_TERMINATION_RAD = 0.5
"""the mimic baseline's early termination: RMS joint error from the reference [rad] (the joint action's
own noise at the start of training, 0.25 rad/unit × std 0.5, is a quarter of it)"""

MIMIC_WEIGHTS = {
    # DeepMimic's split (pose 0.65, velocity 0.1, end effector 0.15, root 0.1), with the root velocity
    # given more weight because it carries the velocity command
    "mimic_joint_pos": 0.5,
    "mimic_joint_vel": 0.05,
    "mimic_end_effector": 0.15,
    "mimic_root_pose": 0.1,
    "mimic_root_vel": 0.2,
}


# -- the BC curriculum's terms (seed 001; its strengths s are RewardCfg weights, its exponents p are 1) --
def _wrap(a: np.ndarray) -> np.ndarray:
    return np.mod(a + np.pi, 2 * np.pi) - np.pi


def inclusion(s: TaskState) -> np.ndarray:
    """R_i = (h0 − 0.5 h), as the seed writes it, floored at 0."""
    return np.maximum(s.base_height - 0.5 * s.height, 0.0)


def height(s: TaskState) -> np.ndarray:
    """R_h = 1 − |h̄ − h|, h̄ the nominal trunk height."""
    return np.maximum(1.0 - np.abs(s.base_height - s.height), 0.0)


def walk_direction(s: TaskState) -> np.ndarray:
    """R_w = 1 − |θ_w − θ_target|/π: world-frame direction of travel vs the commanded one (1 when standing)."""
    target = s.heading_target + np.arctan2(s.cmd[:, 1], s.cmd[:, 0])
    actual = np.arctan2(s.world_lin_vel[:, 1], s.world_lin_vel[:, 0])
    r = 1.0 - np.abs(_wrap(actual - target)) / np.pi
    return np.where(np.linalg.norm(s.cmd[:, :2], axis=1) < 0.05, 1.0, r)


def look_direction(s: TaskState) -> np.ndarray:
    """R_l = 1 − θ_l/π, θ_l the angle between the trunk's heading and the commanded look direction."""
    return 1.0 - np.abs(_wrap(s.yaw - s.heading_target)) / np.pi


def speed_punishment(s: TaskState) -> np.ndarray:
    """‖v − v_target‖ in the horizontal plane [m/s] (its weight is negative)."""
    return np.linalg.norm(s.base_lin_vel[:, :2] - s.cmd[:, :2], axis=1)


BC_CURRICULUM_WEIGHTS = {
    "inclusion": 0.1,
    "height": 0.5,
    "walk_direction": 0.5,
    "look_direction": 0.5,
    "speed_punishment": -1.0,
}

TERMS = {
    f.__name__: f
    for f in (
        mimic_joint_pos,
        mimic_joint_vel,
        mimic_end_effector,
        mimic_root_pose,
        mimic_root_vel,
        inclusion,
        height,
        walk_direction,
        look_direction,
        speed_punishment,
    )
}


# -- the BC curriculum's demonstration ---------------------------------------------------------------
def oscillator_demo(
    actor_obs: torch.Tensor,
    cos_phase: slice,
    swing_joints: tuple[int, ...],
    num_joints: int,
    amplitude: float,
    joint_scale: float,
) -> torch.Tensor:
    """Joint actions (B, joints) of the demonstration x(t) = A cos(ωt) on each swing joint, the rest at q0.

    ω is the gait clock's, so each leg's cos(2πφ) in the observation (columns `cos_phase`) is cos(ωt) at
    that leg's phase: the demonstration is a function of what the policy sees. Actions are in
    joint-action units (q − q0)/scale.
    """
    cos = actor_obs[:, cos_phase]
    u = torch.zeros(actor_obs.shape[0], num_joints, dtype=actor_obs.dtype, device=actor_obs.device)
    u[:, list(swing_joints)] = amplitude * cos / joint_scale
    return u
