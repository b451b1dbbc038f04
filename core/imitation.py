"""Imitation-learning baselines (IML): the reference, its mimic reward, and seed 001's demonstration and terms.

Two ways to learn from the same oscillator that instruction learning (INL) feeds forward:
- **mimic** (seed 000, "Mimic reward for trajectory tracking"): a full joint action space, rewarded for
  tracking the reference q̂ = q0 + a_ff(φ) in joint position and velocity, feet and root (DeepMimic's kernels);
- **seed 001**: behaviour cloning of a harmonic oscillator x(t) = A cos(ωt) on the thigh (the "shoulder")
  alone, plus PPO on the rewards inclusion, height, walking and looking direction and speed punishment.

Every term is a plain function of the env, like those in `rewards.py`, returning (N,) before weight and dt.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import mujoco
import numpy as np
import torch

if TYPE_CHECKING:
    from .env import VelocityEnv

# layout of the actor observation (core.env._observations): the per-leg cos(2πφ) columns
COS_PHASE = slice(57, 61)
LIFT_GRID = np.linspace(0.0, 1.5, 31, dtype=np.float32)
"""thigh flexions [rad] at which the reference feet are tabulated (4× the nominal amplitude is 1.0)"""


# -- the reference motion ---------------------------------------------------------------------------
def reference_feet_table(env: VelocityEnv) -> np.ndarray:
    """Foot positions in the trunk frame (len(LIFT_GRID), 4, 3) when every leg is lifted by each grid value.

    A leg's reference foot depends only on its own lift, so one forward-kinematics pass per grid value
    serves all worlds.
    """
    if getattr(env, "_feet_table", None) is not None:
        return env._feet_table
    m = env.sim.model
    d = mujoco.MjData(m)
    trunk = m.jnt_bodyid[0]
    sites = env.foot_site_ids
    dirs = np.zeros(12, np.float32)
    dirs[1::3], dirs[2::3] = env.robot.swing_dirs
    table = np.zeros((LIFT_GRID.size, 4, 3), np.float32)
    for k, lift in enumerate(LIFT_GRID):
        d.qpos[:] = env.sim.qpos0
        d.qpos[:7] = (0, 0, 0, 1, 0, 0, 0)
        d.qpos[7:] = env.q0 + dirs * lift
        mujoco.mj_kinematics(m, d)
        table[k] = d.site_xpos[sites] - d.xpos[trunk]
    env._feet_table = table
    return table


def reference_feet(env: VelocityEnv) -> np.ndarray:
    """Reference foot positions (N, 4, 3) in the trunk frame, from each leg's current reference lift."""
    table = reference_feet_table(env)
    x = np.clip(env.lift, LIFT_GRID[0], LIFT_GRID[-1])
    i = np.clip(np.searchsorted(LIFT_GRID, x) - 1, 0, LIFT_GRID.size - 2)
    t = ((x - LIFT_GRID[i]) / (LIFT_GRID[i + 1] - LIFT_GRID[i]))[..., None]
    legs = np.arange(4)[None, :]
    return (1 - t) * table[i, legs] + t * table[i + 1, legs]


def actual_feet(env: VelocityEnv) -> np.ndarray:
    """Measured foot positions (N, 4, 3) in the trunk frame."""
    trunk = env.sim.model.jnt_bodyid[0]
    pos = env.site_xpos[:, env.foot_site_ids] - env.sim.xpos[:, trunk, None, :]
    rot = env.sim.xmat[:, trunk].reshape(-1, 3, 3)
    return np.einsum("nfi,nij->nfj", pos, rot).astype(np.float32)


# -- mimic reward (seed 000; the weights w are RewardCfg weights) -------------------------------------
def mimic_joint_pos(env: VelocityEnv) -> np.ndarray:
    return np.exp(-5.0 * np.sum(np.square(env.q0 + env.a_ff - env.q), axis=1))


def mimic_joint_vel(env: VelocityEnv) -> np.ndarray:
    dq_ref = (env.a_ff - env.last_a_ff) / env.dt
    return np.exp(-0.1 * np.sum(np.square(dq_ref - env.dq), axis=1))


def mimic_end_effector(env: VelocityEnv) -> np.ndarray:
    err = np.sum(np.square(reference_feet(env) - actual_feet(env)), axis=(1, 2))
    return np.exp(-40.0 * err)


def mimic_root_pose(env: VelocityEnv) -> np.ndarray:
    """Root height at its nominal value and the trunk level (roll and pitch through projected gravity)."""
    h_err = np.square(env.robot.base_height - env.height)
    return np.exp(-20.0 * h_err - 10.0 * np.sum(np.square(env.projected_gravity[:, :2]), axis=1))


def mimic_root_vel(env: VelocityEnv) -> np.ndarray:
    """The root's reference velocity is the command: (vx, vy, 0) and yaw rate (0, 0, ω)."""
    v_ref = np.concatenate([env.cmd[:, :2], np.zeros((env.num_envs, 1), np.float32)], axis=1)
    w_ref = np.zeros((env.num_envs, 3), np.float32)
    w_ref[:, 2] = env.cmd[:, 2]
    v_err = np.sum(np.square(v_ref - env.base_lin_vel), axis=1)
    w_err = np.sum(np.square(w_ref - env.base_ang_vel), axis=1)
    return np.exp(-2.0 * v_err - 0.2 * w_err)


MIMIC_WEIGHTS = {
    # DeepMimic's split (pose 0.65, velocity 0.1, end effector 0.15, root 0.1), with the root velocity
    # given more weight because it carries the velocity command
    "mimic_joint_pos": 0.5,
    "mimic_joint_vel": 0.05,
    "mimic_end_effector": 0.15,
    "mimic_root_pose": 0.1,
    "mimic_root_vel": 0.2,
}


# -- seed 001's terms (its strengths s are RewardCfg weights; its exponents p are 1) -----------------
def _wrap(a: np.ndarray) -> np.ndarray:
    return np.mod(a + np.pi, 2 * np.pi) - np.pi


def inclusion(env: VelocityEnv) -> np.ndarray:
    """R_i = (h0 − 0.5 h), as the seed writes it, floored at 0."""
    return np.maximum(env.robot.base_height - 0.5 * env.height, 0.0)


def height(env: VelocityEnv) -> np.ndarray:
    """R_h = 1 − |h̄ − h|, h̄ the nominal trunk height."""
    return np.maximum(1.0 - np.abs(env.robot.base_height - env.height), 0.0)


def walk_direction(env: VelocityEnv) -> np.ndarray:
    """R_w = 1 − |θ_w − θ_target|/π: world-frame direction of travel vs the commanded one (1 when standing)."""
    target = env.heading_target + np.arctan2(env.cmd[:, 1], env.cmd[:, 0])
    actual = np.arctan2(env.world_lin_vel[:, 1], env.world_lin_vel[:, 0])
    r = 1.0 - np.abs(_wrap(actual - target)) / np.pi
    return np.where(np.linalg.norm(env.cmd[:, :2], axis=1) < 0.05, 1.0, r)


def look_direction(env: VelocityEnv) -> np.ndarray:
    """R_l = 1 − θ_l/π, θ_l the angle between the trunk's heading and the commanded look direction."""
    return 1.0 - np.abs(_wrap(env.yaw - env.heading_target)) / np.pi


def speed_punishment(env: VelocityEnv) -> np.ndarray:
    """‖v − v_target‖ in the horizontal plane [m/s] (its weight is negative)."""
    return np.linalg.norm(env.base_lin_vel[:, :2] - env.cmd[:, :2], axis=1)


SEED001_WEIGHTS = {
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


# -- seed 001's demonstration ------------------------------------------------------------------------
def oscillator_demo(actor_obs: torch.Tensor, amplitude: float, joint_scale: float) -> torch.Tensor:
    """Joint actions (B, 12) of the demonstration x(t) = A cos(ωt) on each thigh, hip and calf held at q0.

    ω is the gait clock's, so each leg's cos(2πφ) in the observation is cos(ωt) at that leg's phase: the
    demonstration is a function of what the policy sees. Actions are in joint-action units (q − q0)/scale.
    """
    cos = actor_obs[:, COS_PHASE]
    u = torch.zeros(actor_obs.shape[0], 12, dtype=actor_obs.dtype, device=actor_obs.device)
    u[:, 1::3] = amplitude * cos / joint_scale
    return u
