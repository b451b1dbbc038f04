"""The command term: what each world is asked to do (velocity, gait, period and amplitude).

It owns its controls: `controls()` describes the sliders a viewer should build, and `apply()` takes a
value from any client, clamps it to the control's range, and writes it for the chosen worlds. The viewer
stays generic and never trusts a value from the page.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import CommandCfg
from .gaits import GAIT_NAMES


@dataclass(frozen=True)
class Control:
    label: str
    """the exact GUI label"""
    kind: str
    """'slider' or 'dropdown'"""
    low: float = 0.0
    high: float = 1.0
    step: float = 0.01
    default: float | str = 0.0
    options: tuple[str, ...] = ()


class VelocityCommand:
    """Per-world commands: cmd (N, 3) = (vx, vy, yaw rate), period and amplitude scales, gait index."""

    def __init__(self, cfg: CommandCfg, num_envs: int, gait: str, rng: np.random.Generator):
        self.cfg = cfg
        self.n = num_envs
        self.rng = rng
        self.cmd = np.zeros((num_envs, 3), dtype=np.float32)
        self.period_scale = np.ones(num_envs, dtype=np.float32)
        self.amplitude_scale = np.ones(num_envs, dtype=np.float32)
        self.gait_idx = np.full(num_envs, GAIT_NAMES.index(gait), dtype=np.int64)
        self.timer = np.zeros(num_envs, dtype=np.float32)
        self.resample = True
        """False holds commands fixed (eval, and worlds a user has steered)"""
        self.held = np.zeros(num_envs, dtype=bool)
        """worlds whose commands a user set; they are never resampled"""

    def sample(self, ids: np.ndarray) -> None:
        if ids.size == 0:
            return
        ids = ids[~self.held[ids]] if self.resample else ids[:0]
        c, r, k = self.cfg, self.rng, ids.size
        self.cmd[ids, 0] = r.uniform(*c.vx, k)
        self.cmd[ids, 1] = r.uniform(*c.vy, k)
        self.cmd[ids, 2] = r.uniform(*c.yaw, k)
        self.cmd[ids[r.random(k) < c.standing_fraction]] = 0.0
        self.period_scale[ids] = r.uniform(*c.period_scale, k)
        self.amplitude_scale[ids] = r.uniform(*c.amplitude_scale, k)
        if c.gaits:
            self.gait_idx[ids] = np.array([GAIT_NAMES.index(g) for g in c.gaits])[
                r.integers(len(c.gaits), size=k)
            ]
        self.timer[ids] = 0.0

    def tick(self, dt: float) -> None:
        self.timer += dt
        self.sample(np.flatnonzero(self.timer >= self.cfg.resample_s))

    def set_fixed(
        self,
        vx: float,
        vy: float,
        yaw: float,
        period_scale: float = 1.0,
        amplitude_scale: float = 1.0,
        gait: str | None = None,
    ) -> None:
        """Hold every world at one command (evaluation)."""
        self.resample = False
        ids = np.arange(self.n)
        for label, v in (
            ("vx", vx),
            ("vy", vy),
            ("yaw rate", yaw),
            ("period", period_scale),
            ("amplitude", amplitude_scale),
        ):
            self.apply(ids, label, v)
        if gait is not None:
            self.apply(ids, "gait", gait)

    def controls(self) -> list[Control]:
        c = self.cfg
        return [
            Control("vx", "slider", *c.vx, 0.05, 0.5),
            Control("vy", "slider", *c.vy, 0.05, 0.0),
            Control("yaw rate", "slider", *c.yaw, 0.05, 0.0),
            # wider than the training ranges: motion adaption (seed 000) probes beyond them
            Control("period", "slider", 0.5, 1.5, 0.01, 1.0),
            Control("amplitude", "slider", 0.5, 4.0, 0.01, 1.0),
            Control("gait", "dropdown", default="trot", options=GAIT_NAMES),
        ]

    def apply(self, ids: np.ndarray, label: str, value: float | str) -> float | str:
        """Clamp `value` to the control's range and write it to worlds `ids`; return what was written."""
        ctl = {c.label: c for c in self.controls()}.get(label)
        if ctl is None:
            raise ValueError(
                f"unknown command {label!r}; valid: {', '.join(c.label for c in self.controls())}"
            )
        ids = np.asarray(ids, dtype=np.int64)
        self.held[ids] = True
        if ctl.kind == "dropdown":
            if value not in ctl.options:
                raise ValueError(f"unknown {label} {value!r}; valid: {', '.join(ctl.options)}")
            self.gait_idx[ids] = ctl.options.index(value)
            return value
        v = float(value)
        if not np.isfinite(v):
            raise ValueError(f"{label} must be a finite number, got {value!r}")
        v = float(np.clip(v, ctl.low, ctl.high))
        column = {"vx": (self.cmd, 0), "vy": (self.cmd, 1), "yaw rate": (self.cmd, 2)}
        if label in column:
            arr, j = column[label]
            arr[ids, j] = v
        elif label == "period":
            self.period_scale[ids] = v
        else:
            self.amplitude_scale[ids] = v
        return v

    def value(self, world: int, label: str) -> float | str:
        if label == "gait":
            return GAIT_NAMES[int(self.gait_idx[world])]
        return float(
            {
                "vx": self.cmd[world, 0],
                "vy": self.cmd[world, 1],
                "yaw rate": self.cmd[world, 2],
                "period": self.period_scale[world],
                "amplitude": self.amplitude_scale[world],
            }[label]
        )
