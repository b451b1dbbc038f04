"""The command term: what each world is asked to do (velocity, gait, period and amplitude).

`COMMANDS` is the one table of command fields. The training ranges (`CommandCfg`), the controls a page
builds, the evaluation command, the frame's `command` columns, the plots and the recording all read it.
The term owns its controls: `controls()` describes the widgets a viewer builds, and `apply()` takes a
value from any client, clamps it to the control's range and writes it for the chosen worlds. It also owns
how a command is drawn in the scene (`commanded_path`), so the viewer stays generic.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CommandField:
    name: str
    """the config and command-line name (`CommandCfg.yaw`, `leglab eval --yaw`)"""
    label: str
    """the exact GUI label"""
    unit: str
    train_range: tuple[float, float]
    """the default range commands are drawn from in training"""
    gui_range: tuple[float, float] | None
    """the control's range; None uses the training range (motion adaption probes beyond it)"""
    step: float
    """the control's step"""
    default: float
    """what a control starts at and what `leglab eval` commands"""
    measured: str = ""
    """label of the read-only control that shows the measured value (the frame's `velocity` column)"""


COMMANDS: tuple[CommandField, ...] = (
    CommandField("vx", "vx", "m/s", (-1.0, 1.0), None, 0.05, 0.5, measured="vx actual"),
    CommandField("vy", "vy", "m/s", (-0.5, 0.5), None, 0.05, 0.0),
    CommandField("yaw", "yaw rate", "rad/s", (-1.0, 1.0), None, 0.05, 0.0),
    CommandField("period_scale", "period", "× T", (0.7, 1.4), (0.5, 1.5), 0.01, 1.0),
    CommandField("amplitude_scale", "amplitude", "× A", (0.7, 1.5), (0.5, 4.0), 0.01, 1.0),
)
"""the command columns, in frame order: the first three are the body-frame velocity command"""
COMMAND_NAMES = tuple(f.name for f in COMMANDS)
COMMAND_LABELS = tuple(f.label for f in COMMANDS)
VELOCITY_COLUMNS = 3
"""the first three columns command (vx, vy, yaw rate); the frame's `velocity` measures the same three"""


def command_field(key: str) -> CommandField:
    """A field by name or GUI label."""
    for f in COMMANDS:
        if key in (f.name, f.label):
            return f
    raise ValueError(
        f"unknown command {key!r}; valid: {', '.join(COMMAND_LABELS)} (or {', '.join(COMMAND_NAMES)})"
    )


@dataclass(frozen=True)
class Control:
    label: str
    """the exact GUI label"""
    kind: str
    """'slider', 'dropdown', 'checkbox', 'button', 'number' or 'text' (both read-only), or 'scope': a
    checkbox that sends the page's changes to every world instead of its selected one"""
    low: float = 0.0
    high: float = 1.0
    step: float = 0.01
    default: float | str | bool = 0.0
    options: tuple[str, ...] = ()
    folder: str = "Commands"
    """the GUI folder it sits in"""
    refreshed: bool = False
    """the viewer writes it from each frame (the sim's value), so its own writes are not changes"""
    disabled: bool = False


class VelocityCommand:
    """Per-world commands: `values` (N, len(COMMANDS)) in table order, and a gait index per world."""

    def __init__(self, cfg, num_envs: int, gait: str, gait_names: tuple[str, ...], rng: np.random.Generator):
        self.cfg = cfg
        self.n = num_envs
        self.rng = rng
        self.gait_names = gait_names
        self.values = np.zeros((num_envs, len(COMMANDS)), dtype=np.float32)
        self.values[:, VELOCITY_COLUMNS:] = 1.0  # the scales start at the nominal gait
        # views into `values`: the velocity command and the two motion-adaption scales
        self.cmd = self.values[:, :VELOCITY_COLUMNS]
        self.period_scale = self.values[:, COMMAND_NAMES.index("period_scale")]
        self.amplitude_scale = self.values[:, COMMAND_NAMES.index("amplitude_scale")]
        self.gait_idx = np.full(num_envs, self.gait_index(gait), dtype=np.int64)
        self.timer = np.zeros(num_envs, dtype=np.float32)
        self.resample = True
        """False holds commands fixed (eval, and worlds a user has steered)"""
        self.held = np.zeros(num_envs, dtype=bool)
        """worlds whose commands a user set; they are never resampled"""

    def gait_index(self, gait: str) -> int:
        if gait not in self.gait_names:
            raise ValueError(f"unknown gait {gait!r}; valid gaits: {', '.join(self.gait_names)}")
        return self.gait_names.index(gait)

    def sample(self, ids: np.ndarray) -> None:
        if ids.size == 0:
            return
        ids = ids[~self.held[ids]] if self.resample else ids[:0]
        c, r, k = self.cfg, self.rng, ids.size
        for j, f in enumerate(COMMANDS):  # column by column, in table order (the draws' order is fixed)
            self.values[ids, j] = r.uniform(*getattr(c, f.name), k)
            if j == VELOCITY_COLUMNS - 1:
                self.cmd[ids[r.random(k) < c.standing_fraction]] = 0.0
        if c.gaits:
            self.gait_idx[ids] = np.array([self.gait_index(g) for g in c.gaits])[
                r.integers(len(c.gaits), size=k)
            ]
        self.timer[ids] = 0.0

    def tick(self, dt: float) -> None:
        self.timer += dt
        self.sample(np.flatnonzero(self.timer >= self.cfg.resample_s))

    def hold(self, values: dict[str, float], gait: str | None = None) -> None:
        """Hold every world at one command (evaluation): `values` by field name or label."""
        self.resample = False
        ids = np.arange(self.n)
        for key, v in values.items():
            self.apply(ids, key, v)
        if gait is not None:
            self.apply(ids, "gait", gait)

    def controls(self) -> list[Control]:
        out = [
            Control(f.label, "slider", *self._range(f), f.step, f.default, refreshed=True) for f in COMMANDS
        ]
        out.append(
            Control("gait", "dropdown", default=self.gait_names[0], options=self.gait_names, refreshed=True)
        )
        out.append(Control("apply to all", "scope", default=False))
        out += [Control(f.measured, "number", step=0.01, refreshed=True) for f in COMMANDS if f.measured]
        return out

    def _range(self, f: CommandField) -> tuple[float, float]:
        """A control's range: its own, or the training range (which a curriculum may change)."""
        return f.gui_range or getattr(self.cfg, f.name)

    def apply(self, ids: np.ndarray, key: str, value: float | str) -> float | str:
        """Clamp `value` to the control's range and write it to worlds `ids`; return what was written."""
        ids = np.asarray(ids, dtype=np.int64)
        if key == "gait":
            self.gait_idx[ids] = self.gait_index(str(value))
            self.held[ids] = True
            return value
        f = command_field(key)
        v = float(value)
        if not np.isfinite(v):
            raise ValueError(f"{f.label} must be a finite number, got {value!r}")
        v = float(np.clip(v, *self._range(f)))
        self.values[ids, COMMANDS.index(f)] = v
        self.held[ids] = True
        return v

    def value(self, world: int, key: str) -> float | str:
        if key == "gait":
            return self.gait_names[int(self.gait_idx[world])]
        return float(self.values[world, COMMANDS.index(command_field(key))])


def frame_values(frame, k: int) -> dict[str, float | str]:
    """What the refreshed controls show for shown world `k` of a frame: commands, gait, measured values."""
    out: dict[str, float | str] = {
        f.label: round(float(frame.command[k, j]), 4) for j, f in enumerate(COMMANDS)
    }
    out["gait"] = frame.gait[k]
    for j, f in enumerate(COMMANDS[:VELOCITY_COLUMNS]):
        if f.measured:
            out[f.measured] = round(float(frame.velocity[k, j]), 3)
    return out


def commanded_path(frames: list, k: int, start: np.ndarray, yaw0: float) -> np.ndarray:
    """(T, 3) path that world `k` would take from `start` at heading `yaw0` if it tracked each frame's
    body-frame velocity command exactly: the scene draws it beside the actual path."""
    p = np.asarray(start, dtype=np.float64).copy()
    yaw = float(yaw0)
    pts = [p.copy()]
    for a, b in zip(frames[:-1], frames[1:], strict=False):
        dt = max(b.t - a.t, 0.0)
        vx, vy, wz = a.command[k, :VELOCITY_COLUMNS]
        p[0] += (vx * np.cos(yaw) - vy * np.sin(yaw)) * dt
        p[1] += (vx * np.sin(yaw) + vy * np.cos(yaw)) * dt
        yaw += wz * dt
        pts.append(p.copy())
    return np.array(pts)
