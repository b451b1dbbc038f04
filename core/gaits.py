"""Oscillator gait library for instruction learning (seed 000, "Instruction Learning Framework").

Each leg i runs a phase φ_i = frac(t / T + offset_i). A leg is in stance while φ_i < duty and in
swing after, where the feedforward lifts the foot along `swing_profile`. Gaits differ only by their
phase offsets (legs FL, FR, RL, RR) and duty factor, as in MuJoCo Playground's and Walk These Ways'
phase tables.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Gait:
    name: str
    offsets: tuple[float, float, float, float]
    """phase offset of each leg (FL, FR, RL, RR), in cycles"""
    duty: float
    """fraction of the cycle a foot is on the ground"""


GAITS: dict[str, Gait] = {
    g.name: g
    for g in (
        Gait("stand", (0.0, 0.0, 0.0, 0.0), 1.0),
        # lateral-sequence walk in place: one foot at a time, FL → RR → FR → RL
        Gait("step", (0.0, 0.5, 0.75, 0.25), 0.75),
        Gait("trot", (0.0, 0.5, 0.5, 0.0), 0.5),
        Gait("pace", (0.0, 0.5, 0.0, 0.5), 0.5),
        Gait("bound", (0.0, 0.0, 0.5, 0.5), 0.5),
        Gait("pronk", (0.0, 0.0, 0.0, 0.0), 0.5),
    )
}
GAIT_NAMES: tuple[str, ...] = tuple(GAITS)


def get_gait(name: str) -> Gait:
    if name not in GAITS:
        raise ValueError(f"unknown gait {name!r}; valid gaits: {', '.join(GAIT_NAMES)}")
    return GAITS[name]


def gait_tables(names: list[str] | tuple[str, ...] = GAIT_NAMES) -> tuple[np.ndarray, np.ndarray]:
    """Offsets (G, 4) and duty factors (G,) for vectorised lookup by gait index."""
    gaits = [get_gait(n) for n in names]
    return (
        np.array([g.offsets for g in gaits], dtype=np.float32),
        np.array([g.duty for g in gaits], dtype=np.float32),
    )


def leg_phases(clock: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Per-leg phase in [0, 1): clock (N,) in cycles, offsets (N, 4)."""
    return np.mod(clock[:, None] + offsets, 1.0)


def swing_profile(s: np.ndarray) -> np.ndarray:
    """Lift in [0, 1] over swing progress s ∈ [0, 1]: the square root of a half sine, peak at s = 0.5.

    It rises steeply at both ends, so the foot leaves and meets the ground on the gait's schedule despite
    the PD lag (measured: per-foot contact match 0.80 vs 0.75 for a plain half sine, open loop).
    """
    return np.sqrt(np.sin(np.pi * np.clip(s, 0.0, 1.0)))


def swing_lift(phase: np.ndarray, duty: np.ndarray, lead: float = 0.0) -> np.ndarray:
    """Lift (N, 4) for each leg; duty (N,) or (N, 1).

    The lift starts `lead` cycles before the schedule's swing (φ = duty − lead) and ends with it (φ = 1):
    a PD-driven foot leaves the ground that much late. Gaits without a swing (duty 1) never lift.
    """
    duty = np.asarray(duty, dtype=np.float32).reshape(-1, 1)
    start = np.where(duty < 1.0, duty - lead, 1.0)
    s = (phase - start) / np.maximum(1.0 - start, 1e-6)
    return np.where(phase >= start, swing_profile(s), 0.0).astype(np.float32)


def desired_contact(phase: np.ndarray, duty: np.ndarray) -> np.ndarray:
    """Boolean (N, 4): which feet the gait wants on the ground."""
    return phase < np.asarray(duty).reshape(-1, 1)


def feedforward(
    phase: np.ndarray,
    duty: np.ndarray,
    amplitude: np.ndarray,
    swing_dirs: tuple[float, float],
    lead: float = 0.0,
) -> np.ndarray:
    """Joint-space feedforward a_ff (N, 12) added to q0: hip 0, thigh and calf flex to lift the foot.

    amplitude (N,) is the thigh flexion at peak lift [rad]; the calf flexes by swing_dirs[1]/swing_dirs[0] times it,
    which keeps the foot under the hip while it rises.
    """
    lift = swing_lift(phase, duty, lead) * np.asarray(amplitude, dtype=np.float32).reshape(-1, 1)
    return lift_to_joints(lift, swing_dirs)


def lift_to_joints(lift: np.ndarray, swing_dirs: tuple[float, float]) -> np.ndarray:
    """Joint offsets (N, 12) for each leg's lift (N, 4) as thigh flexion [rad]; hips stay at 0."""
    out = np.zeros((lift.shape[0], 4, 3), dtype=np.float32)
    out[:, :, 1] = swing_dirs[0] * lift
    out[:, :, 2] = swing_dirs[1] * lift
    return out.reshape(-1, 12)
