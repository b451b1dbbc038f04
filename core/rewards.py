"""Reward terms: plain functions of the task state, each returning (N,) before its weight and dt.

A term is (function, weight, params): the weight comes from `RewardCfg.weights` (with per-gait
overrides), the params from the function's keyword defaults, overridden by `RewardCfg.params`.
Names and kernels follow seed 003 (Table III) and legged_gym's regularisers.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from . import imitation
from .state import TaskState


def track_lin_vel_xy_exp(s: TaskState, sigma: float = 0.25) -> np.ndarray:
    """exp(−|v_xy − cmd_xy|²/σ²); sigma is σ² [(m/s)²]."""
    err = np.sum(np.square(s.cmd[:, :2] - s.base_lin_vel[:, :2]), axis=1)
    return np.exp(-err / sigma)


def track_ang_vel_z_exp(s: TaskState, sigma: float = 0.25) -> np.ndarray:
    """exp(−(ω_z − cmd_ω)²/σ²); sigma is σ² [(rad/s)²]."""
    err = np.square(s.cmd[:, 2] - s.base_ang_vel[:, 2])
    return np.exp(-err / sigma)


def feet_air_time(s: TaskState, target: float = 0.5) -> np.ndarray:
    """Σ (t_air − target [s]) over feet that just touched down; zero under a standing command."""
    r = np.sum((s.last_air_time - target) * s.first_contact, axis=1)
    return r * (np.linalg.norm(s.cmd[:, :2], axis=1) > 0.1)


def flat_orientation_l2(s: TaskState) -> np.ndarray:
    return np.sum(np.square(s.projected_gravity[:, :2]), axis=1)


def ang_vel_xy_l2(s: TaskState) -> np.ndarray:
    return np.sum(np.square(s.base_ang_vel[:, :2]), axis=1)


def action_rate_l2(s: TaskState) -> np.ndarray:
    return np.sum(np.square(s.feedback - s.last_feedback), axis=1)


def lin_vel_z_l2(s: TaskState) -> np.ndarray:
    return np.square(s.base_lin_vel[:, 2])


def torques_l2(s: TaskState) -> np.ndarray:
    return np.sum(np.square(s.torques), axis=1)


def dof_acc_l2(s: TaskState) -> np.ndarray:
    return np.sum(np.square((s.dq - s.last_dq) / s.dt), axis=1)


def base_height_l2(s: TaskState) -> np.ndarray:
    """(h − h_stand)²: the trunk's height above the ground under the feet against its standing height [m²]
    (seed 002's body-height term, as legged_gym's squared error)."""
    return np.square(s.height - s.base_height)


def collision(s: TaskState) -> np.ndarray:
    """Number of links (thighs) touching something."""
    return np.sum(s.undesired_contacts, axis=1).astype(np.float32)


def gait_contact(s: TaskState) -> np.ndarray:
    """Fraction of feet whose contact matches the gait's schedule."""
    return np.mean(s.contacts == s.desired_contacts, axis=1)


def swing_foot_force(s: TaskState, sigma: float = 100.0) -> np.ndarray:
    """Σ over feet the gait wants in the air of 1 − exp(−F²/σ_F²) (sigma is σ_F² [N²]): a smooth count of
    swing feet that push. With `stance_foot_speed`, Walk These Ways' shaped contact tracking: unlike the
    0/1 `gait_contact`, it says how far a foot is from its schedule."""
    swing = ~s.desired_contacts
    return np.sum(swing * (1.0 - np.exp(-np.square(s.foot_force) / sigma)), axis=1)


def stance_foot_speed(s: TaskState, sigma: float = 0.25) -> np.ndarray:
    """Σ over feet the gait wants on the ground of 1 − exp(−|v_xy|²/σ_v²) (sigma is σ_v² [(m/s)²])."""
    speed2 = np.sum(np.square(s.foot_vel[:, :, :2]), axis=2)
    return np.sum(s.desired_contacts * (1.0 - np.exp(-speed2 / sigma)), axis=1)


TERMS: dict[str, Callable[..., np.ndarray]] = {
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
        base_height_l2,
        gait_contact,
        swing_foot_force,
        stance_foot_speed,
    )
}
TERMS.update(imitation.TERMS)


def get_term(name: str) -> Callable[..., np.ndarray]:
    if name not in TERMS:
        raise ValueError(f"unknown reward term {name!r}; valid terms: {', '.join(TERMS)}")
    return TERMS[name]


def default_params(name: str) -> dict[str, float]:
    """A term's parameters as its function declares them."""
    sig = inspect.signature(get_term(name))
    return {
        p.name: p.default
        for p in list(sig.parameters.values())[1:]
        if p.default is not inspect.Parameter.empty
    }


class RewardTerm(NamedTuple):
    name: str
    fn: Callable[..., np.ndarray]
    weights: np.ndarray
    """(G,) weight × dt per gait index (a gait-conditioned policy's worlds differ)"""
    params: dict[str, float]

    def __call__(self, s: TaskState) -> np.ndarray:
        return self.fn(s, **self.params)


def build_terms(cfg, gait_names: tuple[str, ...], dt: float) -> list[RewardTerm]:
    """The active terms of a `RewardCfg`: those with a non-zero weight for some gait."""
    per_gait = [cfg.for_gait(g) for g in gait_names]
    names = [n for n in dict.fromkeys(k for w in per_gait for k in w) if any(w.get(n, 0.0) for w in per_gait)]
    unknown = set(cfg.params) - set(TERMS)
    if unknown:
        raise ValueError(
            f"reward params for unknown terms {sorted(unknown)}; valid terms: {', '.join(TERMS)}"
        )
    out = []
    for n in names:
        params = default_params(n)
        bad = set(cfg.params.get(n, {})) - set(params)
        if bad:
            raise ValueError(
                f"reward term {n!r} has no parameter {sorted(bad)}; its parameters: {sorted(params)}"
            )
        w = np.array([w.get(n, 0.0) * dt for w in per_gait], np.float32)
        out.append(RewardTerm(n, get_term(n), w, params | cfg.params.get(n, {})))
    return out
