"""The command term: what each world is asked to do (velocity, gait, period and amplitude).

`COMMANDS` is the one table of command fields. The training ranges (`CommandCfg`), the controls a page
builds, the evaluation command, the frame's `command` columns, the plots and the recording all read it.
The term owns its controls: `controls()` describes the widgets a viewer builds, and `apply()` takes a
value from any client, clamps it to the control's range and writes it for the chosen worlds. It also owns
how a command is drawn in the scene (`commanded_path`), so the viewer stays generic.
"""

from __future__ import annotations

import json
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
    """'slider', 'dropdown', 'checkbox', 'button', 'number' or 'text' (both read-only), 'scope': a
    checkbox that sends the page's changes to every world instead of its selected one, or 'drive': the
    field the page's key and gamepad script (static/drive.js) writes its messages to"""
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
        self.gait_timer = np.full(num_envs, np.inf, dtype=np.float32)
        """seconds until each world's next gait change (inf: none; gait-conditioned training draws them)"""
        self.resample = True
        """False holds commands fixed (eval, and worlds a user has steered)"""
        self.within_episodes = True
        """False draws commands and gaits only at resets (a gait-conditioned run's first stage)"""
        self.gait_changes = True
        """False keeps each world's gait for its episode while its commands resample (`gait_changes_from_steps`)"""
        self.held = np.zeros(num_envs, dtype=bool)
        """worlds whose commands a user set; they are never resampled"""
        self.drive_target = np.zeros((num_envs, VELOCITY_COLUMNS), dtype=np.float32)
        """what a driver (keys or a gamepad on a page) asks of each world [m/s, m/s, rad/s]"""
        self.driving = np.zeros(num_envs, dtype=bool)
        """worlds whose velocity command ramps towards `drive_target`"""
        self.drive_stamp = np.zeros(num_envs, dtype=np.float64)
        """wall time of each world's last drive message (a page that went quiet lets go: `release_stale`)"""
        self.heading_mode = bool(cfg.heading)
        """yaw-rate commands steer to a drawn heading (CommandCfg.heading, resolved by the env)"""
        self.heading = np.zeros(num_envs, dtype=np.float32)
        """the heading each steering world was told to walk in [rad]"""
        self.steering = np.zeros(num_envs, dtype=bool)
        """worlds whose yaw-rate command comes from their heading"""

    def gait_index(self, gait: str) -> int:
        if gait not in self.gait_names:
            raise ValueError(f"unknown gait {gait!r}; valid gaits: {', '.join(self.gait_names)}")
        return self.gait_names.index(gait)

    def sample(self, ids: np.ndarray, gait: bool = True) -> None:
        """Draw new commands for worlds `ids`: at a reset (`gait`: the gait too) or a resample."""
        if ids.size == 0:
            return
        ids = self._drawable(ids)
        c, r, k = self.cfg, self.rng, ids.size
        for j, f in enumerate(COMMANDS):  # column by column, in table order (the draws' order is fixed)
            self.values[ids, j] = r.uniform(*getattr(c, f.name), k)
            if j == VELOCITY_COLUMNS - 1:
                standing = r.random(k) < c.standing_fraction
                self.cmd[ids[standing]] = 0.0
        if self.heading_mode:
            self.heading[ids] = r.uniform(-np.pi, np.pi, k)
            self.steering[ids] = ~standing
        if gait:
            self.change_gait(ids)
            if c.gaits and c.gait_change_share < 1.0:  # drawn only then, so the draws' order stays as it was
                self.gait_timer[ids[r.random(k) >= c.gait_change_share]] = np.inf
        self.timer[ids] = 0.0

    def steer(self, yaw: np.ndarray) -> None:
        """Heading commands: each steering world's yaw-rate command turns it towards its heading."""
        if not self.heading_mode:
            return
        s = self.steering & ~self.held & self.resample
        if not s.any():
            return
        err = np.angle(np.exp(1j * (self.heading[s] - yaw[s])))
        lo, hi = self.cfg.yaw
        self.cmd[s, 2] = np.clip(self.cfg.heading_gain * err, lo, hi)

    def _drawable(self, ids: np.ndarray) -> np.ndarray:
        """The worlds of `ids` whose commands may be drawn: none while held (eval), never a user's."""
        return ids[~self.held[ids]] if self.resample else ids[:0]

    def change_gait(self, ids: np.ndarray) -> None:
        """A gait-conditioned run's worlds `ids` draw a gait, and when they will next change it."""
        c, r, k = self.cfg, self.rng, ids.size
        if not c.gaits or k == 0:
            return
        if weights := c.draw_weights():
            odds = np.array([weights.get(g, 1.0) for g in c.gaits])
            drawn = r.choice(len(c.gaits), size=k, p=odds / odds.sum())
        else:  # r.integers, as before the odds existed, so that even draws stay the same
            drawn = r.integers(len(c.gaits), size=k)
        self.gait_idx[ids] = np.array([self.gait_index(g) for g in c.gaits])[drawn]
        self.gait_timer[ids] = r.uniform(*c.gait_change_s, k)

    def tick(self, dt: float) -> None:
        if self.driving.any():
            self._ramp(dt)
        if not self.within_episodes:
            return
        self.timer += dt
        self.sample(np.flatnonzero(self.timer >= self.cfg.resample_s), gait=False)
        if not self.gait_changes:
            return
        self.gait_timer -= dt
        due = np.flatnonzero(self.gait_timer <= 0.0)
        if due.size:
            due = self._drawable(due)
            self.gait_timer[due] = np.inf
            self.change_gait(due)

    def hold(self, values: dict[str, float], gait: str | None = None) -> None:
        """Hold every world at one command (evaluation): `values` by field name or label."""
        self.resample = False
        ids = np.arange(self.n)
        for key, v in values.items():
            self.apply(ids, key, v)
        if gait is not None:
            self.apply(ids, "gait", gait)

    # -- driving from a page: keys or a gamepad -----------------------------------------------------
    def drive(self, ids: np.ndarray, message: str, now: float) -> dict:
        """Take a page's drive message (see `parse_drive`) for worlds `ids`; return what was set.

        The velocity command then ramps towards the stick (`DRIVE_RAMP`), and back to zero once released.
        """
        ids = np.asarray(ids, dtype=np.int64)
        msg = parse_drive(message, len(self.gait_names))
        out: dict = {}
        if "v" in msg:
            f = COMMANDS[:VELOCITY_COLUMNS]
            lo = np.array([self._range(c)[0] for c in f], np.float32)
            hi = np.array([self._range(c)[1] for c in f], np.float32)
            stick = np.asarray(msg["v"], np.float32)
            target = np.where(stick >= 0, stick * hi, -stick * lo)  # full stick is the control's end
            self.drive_target[ids] = target
            self.driving[ids] = True
            self.drive_stamp[ids] = now
            self.held[ids] = True
            out["target"] = [round(float(x), 3) for x in target]
        if "gait" in msg:
            out["gait"] = self.apply(ids, "gait", self.gait_names[msg["gait"] - 1])
        return out

    def release_stale(self, now: float, after_s: float = 1.5) -> None:
        """A driver that sent nothing for `after_s` [s of wall clock] let go: its worlds ramp to zero."""
        stale = self.driving & (now - self.drive_stamp > after_s)
        self.drive_target[stale] = 0.0

    def _ramp(self, dt: float) -> None:
        d = np.flatnonzero(self.driving)
        cmd, target = self.cmd[d], self.drive_target[d]
        # speeding up is gentle, slowing down twice as quick: a released key stops the robot soon
        braking = (target - cmd) * cmd < 0
        rate = np.where(braking, 2.0, 1.0) * DRIVE_RAMP * dt
        new = cmd + np.clip(target - cmd, -rate, rate)
        self.cmd[d] = np.where(np.abs(target - new) < 1e-5, target, new)  # no float dust short of the stick
        done = np.all((target == 0.0) & (self.cmd[d] == 0.0), axis=1)
        self.driving[d[done]] = False

    def controls(self) -> list[Control]:
        out = [
            Control(f.label, "slider", *self._range(f), f.step, f.default, refreshed=True) for f in COMMANDS
        ]
        out.append(
            Control("gait", "dropdown", default=self.gait_names[0], options=self.gait_names, refreshed=True)
        )
        out.append(Control("apply to all", "scope", default=False))
        out += [Control(f.measured, "number", step=0.01, refreshed=True) for f in COMMANDS if f.measured]
        out.append(Control("commands", "text", refreshed=True))
        out.append(Control("drive", "drive"))
        return out

    def describe(self, world: int) -> str:
        """Whether a world's commands are held (a user set them) or drawn, for the page."""
        if self.driving[world]:
            return "driven (keys or gamepad); all held"
        if self.held[world] or not self.resample:
            return "held: all set here, none drawn"
        if not self.within_episodes:
            return "drawn at each reset"
        return f"drawn: new ones in {max(self.cfg.resample_s - float(self.timer[world]), 0.0):.0f} s"

    def _range(self, f: CommandField) -> tuple[float, float]:
        """A control's range: its own, or the training range (which a curriculum may change)."""
        return f.gui_range or getattr(self.cfg, f.name)

    def apply(self, ids: np.ndarray, key: str, value: float | str) -> float | str:
        """Clamp `value` to the control's range and write it to worlds `ids`; return what was written."""
        ids = np.asarray(ids, dtype=np.int64)
        if key == "gait":
            idx = self.gait_index(str(value))
            self.held[ids] = True
            self.gait_idx[ids] = idx
            return value
        f = command_field(key)
        v = float(value)
        if not np.isfinite(v):
            raise ValueError(f"{f.label} must be a finite number, got {value!r}")
        v = float(np.clip(v, *self._range(f)))
        j = COMMANDS.index(f)
        self.held[ids] = True  # first, so that a reader on another thread never sees the value as drawn
        self.values[ids, j] = v
        if j < VELOCITY_COLUMNS:  # a slider moved by hand takes the world back from a driver
            self.driving[ids] = False
            self.drive_target[ids] = 0.0
        return v

    def value(self, world: int, key: str) -> float | str:
        if key == "gait":
            return self.gait_names[int(self.gait_idx[world])]
        return float(self.values[world, COMMANDS.index(command_field(key))])


DRIVE_RAMP = np.array([0.5, 0.5, 1.0], np.float32)
"""how fast a held key or stick moves the velocity command [m/s², m/s², rad/s²]; twice this back to zero"""


def parse_drive(message: str, num_gaits: int) -> dict:
    """A page's drive message: JSON with `seq` (a counter, so a repeat is still a change), and `v`, the stick
    as three numbers in [−1, 1] for vx, vy and yaw rate, and/or `gait`, a number key (1 = the first gait)."""
    try:
        msg = json.loads(message)
    except json.JSONDecodeError as e:
        raise ValueError(f"a drive message is JSON, got {message[:80]!r} ({e.msg})") from None
    if not isinstance(msg, dict) or not set(msg) <= {"seq", "v", "gait"}:
        raise ValueError(f"a drive message has keys seq, v and gait, got {message[:80]!r}")
    out: dict = {}
    if "v" in msg:
        v = msg["v"]
        if not (
            isinstance(v, list) and len(v) == VELOCITY_COLUMNS and all(isinstance(x, int | float) for x in v)
        ):
            raise ValueError(f"drive v is three numbers (vx, vy, yaw stick), got {v!r}")
        if not all(np.isfinite(v)):
            raise ValueError(f"drive v must be finite, got {v!r}")
        out["v"] = [float(np.clip(x, -1.0, 1.0)) for x in v]
    if "gait" in msg:
        g = msg["gait"]
        if not isinstance(g, int) or not 1 <= g <= num_gaits:
            raise ValueError(f"drive gait is a number key 1–{num_gaits}, got {g!r}")
        out["gait"] = g
    return out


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
