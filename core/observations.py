"""Observation terms: a name, a function of the task state, and a scale; the layout is computed.

The actor sees `ACTOR_TERMS`; the critic sees the same plus `PRIVILEGED_TERMS` (asymmetric actor-critic).
Code asks a layout for a term's columns (`layout.slice("phase_cos")`) rather than writing them out.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .state import TaskState


@dataclass(frozen=True)
class ObsTerm:
    name: str
    fn: Callable[[TaskState], np.ndarray]
    """(N, d) or (N,) of the state, before the scale"""
    scale: float | tuple[float, ...] = 1.0
    """multiplies the term (one factor, or one per column)"""
    unit: str = "1"
    """unit of the term before its scale (an export writes it into the deploy contract)"""
    meaning: str = ""
    """what a controller outside leglab computes for it (deploy/SCHEMA.md)"""


def _col(x: np.ndarray) -> np.ndarray:
    return x[:, None] if x.ndim == 1 else x


ACTOR_TERMS: tuple[ObsTerm, ...] = (
    ObsTerm("base_ang_vel", lambda s: s.base_ang_vel, 0.25, "rad/s", "trunk angular velocity, sensor 'gyro'"),
    ObsTerm("projected_gravity", lambda s: s.projected_gravity, 1.0, "1", "unit gravity in the trunk frame"),
    ObsTerm("velocity_command", lambda s: s.cmd, (2.0, 2.0, 0.25), "m/s, m/s, rad/s", "vx, vy, yaw rate"),
    ObsTerm("period_scale", lambda s: s.period_scale, 1.0, "1", "gait period command"),
    ObsTerm("amplitude_scale", lambda s: s.amplitude_scale, 1.0, "1", "feedforward amplitude command"),
    ObsTerm(
        "gait",
        lambda s: s.gait_onehot,
        1.0,
        "1",
        "one-hot over gaits.names; over a gait change it moves from the old gait's to the new one's with the "
        "phase offsets",
    ),
    ObsTerm("joint_pos", lambda s: s.q - s.q0, 1.0, "rad", "q - default_pose, policy joint order"),
    ObsTerm("joint_vel", lambda s: s.dq, 0.05, "rad/s", "joint velocities, policy joint order"),
    ObsTerm("last_feedback", lambda s: s.feedback, 1.0, "rad", "the learned part of the last action"),
    ObsTerm("phase_sin", lambda s: np.sin(2 * np.pi * s.phase), 1.0, "1", "sin(2 pi phase) per leg"),
    ObsTerm("phase_cos", lambda s: np.cos(2 * np.pi * s.phase), 1.0, "1", "cos(2 pi phase) per leg"),
    ObsTerm("feedforward", lambda s: s.a_ff, 1.0, "rad", "the gait feedforward a_ff per joint"),
)
PRIVILEGED_TERMS: tuple[ObsTerm, ...] = (
    ObsTerm("base_lin_vel", lambda s: s.base_lin_vel, 2.0, "m/s"),
    ObsTerm("height", lambda s: s.height - s.base_height, 1.0, "m"),
    ObsTerm("foot_contacts", lambda s: s.contacts.astype(np.float32)),
    ObsTerm("friction", lambda s: s.friction),
)
DR_TERMS: tuple[ObsTerm, ...] = (
    ObsTerm(
        "dr_params",
        lambda s: s.dr_params,
        1.0,
        "mixed",
        "domain randomization's drawn values (core.randomization)",
    ),
)
"""the critic's view of domain randomization, while it is on"""
SCAN_TERMS: tuple[ObsTerm, ...] = (
    ObsTerm(
        "height_scan", lambda s: s.height_scan, 5.0, "m", "foot height above the ground at 5 points per foot"
    ),
)
"""the ground around the feet, with `EnvCfg.height_scan`"""
MAP_TERMS: tuple[ObsTerm, ...] = (
    ObsTerm(
        "height_map",
        lambda s: s.height_map,
        5.0,
        "m",
        "trunk height above the ground, less its standing height, at the map's points (deploy/SCHEMA.md)",
    ),
)
"""the ground around the trunk, in the actor's view, with `EnvCfg.height_map`"""


class ObsLayout:
    """Which columns each term fills, measured once on a real state."""

    def __init__(self, terms: tuple[ObsTerm, ...], state: TaskState):
        self.terms = terms
        self.slices: dict[str, slice] = {}
        start = 0
        for t in terms:
            d = _col(np.asarray(t.fn(state))).shape[1]
            self.slices[t.name] = slice(start, start + d)
            start += d
        self.dim = start

    def slice(self, name: str) -> slice:
        if name not in self.slices:
            raise ValueError(f"no observation term {name!r}; terms: {', '.join(self.slices)}")
        return self.slices[name]

    def compute(self, state: TaskState) -> np.ndarray:
        parts = [
            _col(np.asarray(t.fn(state), np.float32)) * np.asarray(t.scale, np.float32) for t in self.terms
        ]
        return np.concatenate(parts, axis=1, dtype=np.float32)

    def require_finite(self, x: np.ndarray) -> None:
        """Raise naming the terms whose columns of `x` (N, dim) hold a NaN or an infinity. The env checks its
        own outputs in numpy (rsl_rl's check, off in `PPOCfg.to_rsl_rl`, cost 0.7 ms a step in torch ops)."""
        if np.isfinite(x).all():
            return
        bad = [n for n, s in self.slices.items() if not np.isfinite(x[:, s]).all()]
        worlds = np.flatnonzero(~np.isfinite(x).all(axis=1))
        raise ValueError(
            f"observation terms {bad} hold NaN or inf in worlds {worlds[:8].tolist()}: a term's fault or a "
            "corrupt per-world parameter, since a world whose physics broke is reset before any term reads it"
        )

    def describe(self) -> list[dict]:
        """The layout as data: name, columns and scale of each term (for configs and exports)."""
        return [
            {
                "name": t.name,
                "start": self.slices[t.name].start,
                "stop": self.slices[t.name].stop,
                "scale": t.scale,
                "unit": t.unit,
                "meaning": t.meaning,
            }
            for t in self.terms
        ]
