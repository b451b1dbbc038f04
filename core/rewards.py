"""Reward terms: plain functions of the env state, each returning (N,) before its weight and dt.

Names and kernels follow seed 003 (Table III) and legged_gym's regularisers.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from . import imitation

if TYPE_CHECKING:
    from .env import VelocityEnv


def track_lin_vel_xy_exp(env: VelocityEnv) -> np.ndarray:
    err = np.sum(np.square(env.cmd[:, :2] - env.base_lin_vel[:, :2]), axis=1)
    return np.exp(-err / env.cfg.rewards.tracking_sigma)


def track_ang_vel_z_exp(env: VelocityEnv) -> np.ndarray:
    err = np.square(env.cmd[:, 2] - env.base_ang_vel[:, 2])
    return np.exp(-err / env.cfg.rewards.tracking_sigma)


def feet_air_time(env: VelocityEnv) -> np.ndarray:
    """Σ (t_air − target) over feet that just touched down; zero under a standing command."""
    r = np.sum((env.last_air_time - env.cfg.rewards.air_time_target) * env.first_contact, axis=1)
    return r * (np.linalg.norm(env.cmd[:, :2], axis=1) > 0.1)


def flat_orientation_l2(env: VelocityEnv) -> np.ndarray:
    return np.sum(np.square(env.projected_gravity[:, :2]), axis=1)


def ang_vel_xy_l2(env: VelocityEnv) -> np.ndarray:
    return np.sum(np.square(env.base_ang_vel[:, :2]), axis=1)


def action_rate_l2(env: VelocityEnv) -> np.ndarray:
    return np.sum(np.square(env.feedback - env.last_feedback), axis=1)


def lin_vel_z_l2(env: VelocityEnv) -> np.ndarray:
    return np.square(env.base_lin_vel[:, 2])


def torques_l2(env: VelocityEnv) -> np.ndarray:
    return np.sum(np.square(env.torques), axis=1)


def dof_acc_l2(env: VelocityEnv) -> np.ndarray:
    return np.sum(np.square((env.dq - env.last_dq) / env.dt), axis=1)


def collision(env: VelocityEnv) -> np.ndarray:
    """Number of thighs touching something."""
    return np.sum(env.undesired_contacts, axis=1).astype(np.float32)


def gait_contact(env: VelocityEnv) -> np.ndarray:
    """Fraction of feet whose contact matches the gait's schedule (optional, not in the default table)."""
    return np.mean(env.contacts == env.desired_contacts, axis=1)


def swing_foot_force(env: VelocityEnv) -> np.ndarray:
    """Σ over feet the gait wants in the air of 1 − exp(−F²/σ_F²): a smooth count of swing feet that push.

    With `stance_foot_speed`, Walk These Ways' shaped contact tracking: unlike the 0/1 `gait_contact`, it
    says how far a foot is from its schedule.
    """
    force = env.sensordata[:, env.foot_idx]
    swing = ~env.desired_contacts
    return np.sum(swing * (1.0 - np.exp(-np.square(force) / env.cfg.rewards.foot_force_sigma)), axis=1)


def stance_foot_speed(env: VelocityEnv) -> np.ndarray:
    """Σ over feet the gait wants on the ground of 1 − exp(−|v_xy|²/σ_v²): stance feet that slide or lift."""
    speed2 = np.sum(np.square(env.foot_vel[:, :, :2]), axis=2)
    stance = env.desired_contacts
    return np.sum(stance * (1.0 - np.exp(-speed2 / env.cfg.rewards.foot_speed_sigma)), axis=1)


TERMS = {
    f.__name__: f
    for f in (
        track_lin_vel_xy_exp,
        track_ang_vel_z_exp,
        feet_air_time,
        flat_orientation_l2,
        ang_vel_xy_l2,
        action_rate_l2,
        lin_vel_z_l2,
        torques_l2,
        dof_acc_l2,
        collision,
        gait_contact,
        swing_foot_force,
        stance_foot_speed,
    )
}
TERMS.update(imitation.TERMS)


def get_term(name: str):
    if name not in TERMS:
        raise ValueError(f"unknown reward term {name!r}; valid terms: {', '.join(TERMS)}")
    return TERMS[name]
