"""Typed configuration of the velocity task (mjlab style: fields carry units in their docstrings)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace

from .commands import command_field
from .randomization import DRCfg
from .terrain.grid import GridCfg
from .terrain.levels import LevelCfg

ACTIONS = ("instruction", "joint")


def _train_range(name: str):
    return field(default_factory=lambda: command_field(name).train_range)


@dataclass
class CommandCfg:
    """The ranges commands are drawn from; the fields and their defaults come from core.commands.COMMANDS."""

    vx: tuple[float, float] = _train_range("vx")
    """forward velocity command range [m/s]"""
    vy: tuple[float, float] = _train_range("vy")
    """lateral velocity command range [m/s]"""
    yaw: tuple[float, float] = _train_range("yaw")
    """yaw-rate command range [rad/s]"""
    period_scale: tuple[float, float] = _train_range("period_scale")
    """gait period multiplier range (motion adaption)"""
    amplitude_scale: tuple[float, float] = _train_range("amplitude_scale")
    """feedforward amplitude multiplier range (motion adaption)"""
    resample_s: float = 10.0
    """time between command resamples [s]"""
    standing_fraction: float = 0.1
    """fraction of resamples that command zero velocity"""
    heading: bool | None = None
    """legged_gym's heading commands: each draw picks a heading and the yaw-rate command steers to it,
    ω = clip(heading_gain · (heading − yaw)), so a robot walks away from its start in a line rather than
    in a circle of radius v/ω (the level curriculum promotes on distance from the start). None: on for the
    terrain grid, off elsewhere"""
    heading_gain: float = 0.5
    """yaw-rate command per radian of heading error [1/s]"""
    gaits: tuple[str, ...] = ()
    """gaits drawn per world at each reset and at random times within an episode, which makes the policy
    gait-conditioned (the gait is in its observation); empty keeps every world on `EnvCfg.gait`"""
    changes_from_steps: int = 8_000_000
    """a gait-conditioned run keeps each world's gait and command for its whole episode (drawn at a reset)
    until the run holds this many env steps; the gait changes and command resamples within episodes start
    after (the gait changes from `gait_changes_from_steps`). With them from the start, no multi-gait run here
    learned to walk (reports/gaits/NOTES.md)"""
    gait_changes_from_steps: int | None = 17_000_000
    """when gait changes within episodes start [env steps], if later than the command resamples'
    `changes_from_steps`; None starts both together. Five-gait runs of 20 M env steps kept their gaits'
    contact match best with changes in their last 3 M (with them from 8 M: trot's fell to 0.60-0.78), and
    the shared MLP then survived every change (reports/gaits/NOTES.md)"""
    gait_change_s: tuple[float, float] = (2.0, 8.0)
    """range of the time between a world's gait changes within an episode [s] (gait-conditioned runs only);
    a change moves the legs to the new gait over `ActionCfg.gait_change_cycles` (core.gaits.GaitBlend)"""
    gait_change_share: float = 0.5
    """fraction of episodes whose gait changes within them (drawn per world at each reset); the rest keep
    the gait they drew for the whole episode (gait-conditioned runs only), so each gait is still learnt
    steady while the changes are"""
    gait_draw_weights: dict[str, float] | None = None
    """relative odds of drawing each of `gaits` (a gait left out weighs 1); empty draws them evenly. A gait
    the policy learns slowly can be drawn more often (gait-conditioned runs only). None: `CONDITIONED_DRAWS`
    for the gaits drawn (pronk twice as often: a five-gait policy fell 0.4-0.5 s into bound → pronk, and
    drawn twice it survived steady pronk 0.98 against 0.92, reports/gaits/NOTES.md)"""

    def draw_weights(self) -> dict[str, float]:
        """The odds the gaits are drawn by (`gait_draw_weights`, its None resolved)."""
        if self.gait_draw_weights is not None:
            return dict(self.gait_draw_weights)
        return {g: w for g, w in CONDITIONED_DRAWS.items() if g in self.gaits}


CONDITIONED_DRAWS: dict[str, float] = {"pronk": 2.0}
"""the draw odds a gait-conditioned run gives these gaits when `CommandCfg.gait_draw_weights` is None"""


CONDITIONED_STRIDES: dict[str, float] = {"pace": 2.5, "pronk": 1.5}
"""the stride gains a gait-conditioned run gives these gaits when `ActionCfg.gait_strides` is None"""
STRIDES_SAVED_AS_NONE: dict[str, float] = {"pace": 2.0, "pronk": 1.5}
"""what a gait-conditioned run saved with `gait_strides` None trained with (config.json now holds the table)"""


@dataclass
class ActionCfg:
    kind: str = "instruction"
    """'instruction': a = q0 + a_ff(phase) + k_b·tanh(u); 'joint': a = q0 + scale·u"""
    bound: float = 0.3
    """k_b, the bound on the learned feedback of the instruction action [rad]"""
    joint_scale: float = 0.25
    """scale of the joint action [rad per unit]"""
    period: float = 0.5
    """nominal gait period T [s] (2 Hz)"""
    gait_periods: dict[str, float] = field(default_factory=lambda: {"step": 0.8, "hop": 0.4})
    """per-gait overrides of `period` [s] (why step has its own: reports/gaits/NOTES.md)"""
    amplitude: float = 0.35
    """nominal feedforward thigh flexion at peak swing [rad] (0.25 before issue 19: a higher swing keeps the
    feet off the ground for the scheduled time, contact match 0.72 → 0.84 on trot)"""
    stride: float = 1.0
    """gain of the stride the feedforward carries (core.stride): 1 sweeps each stance foot back at the
    commanded body velocity, 0 leaves the lift alone (before issue 19: the trot met its speed target in
    0.75 M env steps with it, not in 2.5 M without)"""
    gait_strides: dict[str, float] | None = None
    """per-gait overrides of `stride`. None: `CONDITIONED_STRIDES` for gait-conditioned runs
    (`CommandCfg.gaits`), none for one-gait runs. A five-gait policy's pace and pronk walked at 0.2 m/s of
    a 0.5 m/s command at gain 1; the same policy, evaluated at 2, walked pace at 0.38 m/s. Trained at 2,
    pace walked at 0.29-0.35 m/s; at 2.5, 0.37-0.41 (reports/gaits/NOTES.md)"""
    phase_lead: float = 0.1
    """the feedforward (lift and stride) runs this many cycles ahead of the contact schedule, covering the
    PD lag: lift-off and touchdown both move earlier (unlike `swing_lead`, which only starts the lift early;
    measured on trot, feet left the ground 0.12 cycle late without it)"""
    gait_phase_leads: dict[str, float] = field(default_factory=lambda: {"step": 0.05})
    """per-gait overrides of `phase_lead` [cycles]. The lag it covers is a time, and step's 0.8 s period
    made 0.1 cycle 80 ms: a five-gait policy's step feet then ran 40 ms ahead of the schedule (contact match
    0.70 at 0.1, 0.82 at 0.05, in evaluation alone; trained with 0.05, 0.85; reports/gaits/NOTES.md)"""
    swing_lead: float = 0.0
    """the feedforward starts each swing this many cycles before the gait's schedule, to cover the PD lag
    (off by default: reports/gaits/NOTES.md)"""
    gait_change_cycles: float = 1.0
    """how long a gait change takes, in cycles of the new gait (core.gaits.GaitBlend). Policies trained with
    few or no changes within episodes survived switches far better at 0.5 (reports/gaits/NOTES.md)"""
    gait_change_align: bool = True
    """a gait change also shifts all of the new gait's offsets by the one amount that moves the legs least
    (core.gaits.least_move_shift): bound → pronk moves each pair a quarter cycle instead of the hind pair half
    a cycle. Runs saved before it load with it off, as they trained"""
    gait_change_phase: float | None = None
    """a commanded gait change waits until the world's gait phase ((clock + its aligned shift) mod 1) next
    passes this phase [cycles], so every change starts at the same point of the cycle (None: at once,
    wherever the clock is). Off for training: evaluated with it at 0.0 (`leglab eval --gait-change-phase 0`),
    policies trained without it switched every 2 s at 0.44 → 1.00, 0.98 → 1.00, 0.86 → 0.02, 1.00 → 0.80;
    two trained with it for their last 3.1 M steps 0.97 and 0.11 (reports/gaits/NOTES.md)"""

    start_fade: bool | None = None
    """after a reset, the feedforward (lift and stride) fades in from standing over `gait_change_cycles`
    (all feet on the ground while its gain is under one half), instead of starting mid-gait while the robot
    lands from its spawn height. None: on for gait-conditioned runs (`CommandCfg.gaits`), off elsewhere.
    Measured: a five-gait policy's step fell in 34 % of its starts without it, 2 % with it
    (reports/gaits/NOTES.md)"""

    def period_for(self, gait: str) -> float:
        """The nominal period [s] of `gait`; the period command scales it."""
        return float(self.gait_periods.get(gait, self.period))

    def strides(self, conditioned: bool = False) -> dict[str, float]:
        """The per-gait stride gains (`gait_strides`, its None resolved); `conditioned`: in a gait-conditioned
        run."""
        if self.gait_strides is not None:
            return dict(self.gait_strides)
        return dict(CONDITIONED_STRIDES) if conditioned else {}

    def stride_for(self, gait: str, conditioned: bool = False) -> float:
        """The stride gain of `gait`; `conditioned`: in a gait-conditioned run (what None resolves by)."""
        return float(self.strides(conditioned).get(gait, self.stride))

    def lead_for(self, gait: str) -> float:
        """How far `gait`'s feedforward runs ahead of its contact schedule [cycles]."""
        return float(self.gait_phase_leads.get(gait, self.phase_lead))


@dataclass
class RewardCfg:
    weights: dict[str, float] = field(
        default_factory=lambda: {
            # seed 003, Table III
            "track_lin_vel_xy_exp": 1.5,
            "track_ang_vel_z_exp": 0.75,
            "feet_air_time": 0.01,
            "flat_orientation_l2": -2.5,
            "ang_vel_xy_l2": -0.01,
            "action_rate_l2": -0.005,
            # the usual regularisers (legged_gym's scales)
            "lin_vel_z_l2": -2.0,
            "torques_l2": -1e-5,
            "dof_acc_l2": -2.5e-7,
            "collision": -1.0,
            # keeps the feet on the gait's schedule (Walk These Ways' contact term)
            "gait_contact": 0.5,
        }
    )
    """reward term name (a function in core.rewards) → weight; each term is multiplied by the env dt"""
    gait_weights: dict[str, dict[str, float]] = field(
        default_factory=lambda: {
            "step": {"gait_contact": 4.0},
            "pace": {"gait_contact": 2.0},
            "bound": {"gait_contact": 2.0},
            "pronk": {"gait_contact": 4.0},
            # the biped's jumps leave the ground only with a strong contact term, and the vertical-velocity
            # penalty would fight the take-off (reports/biped_gaits/README.md)
            "jump": {"gait_contact": 4.0, "lin_vel_z_l2": 0.0},
            "hop": {"gait_contact": 4.0, "lin_vel_z_l2": 0.0},
        }
    )
    """per-gait overrides of `weights` (how they were chosen: reports/gaits/NOTES.md)"""
    grid_weights: dict[str, float] = field(default_factory=lambda: {"base_height_l2": -30.0})
    """terms added to `weights` on the terrain grid (`terrain='grid'`): without a height term, the grid's
    policy walked with its trunk at 0.17 m, 10 cm under its standing height, so 12 cm boxes and stair risers
    hit the trunk and a foot slipping into a stones' crack took it under `min_height` (reports/terrain/NOTES.md)"""
    params: dict[str, dict[str, float]] = field(default_factory=dict)
    """per-term parameters over the defaults its function declares (e.g. {"track_lin_vel_xy_exp":
    {"sigma": 0.25}}: σ² of the tracking kernel [(m/s)²])"""
    scale: float = 1.0
    """strength of the extrinsic reward: the summed terms are multiplied by it (seed 001's curriculum)"""

    def for_gait(self, gait: str) -> dict[str, float]:
        """The reward weights a policy of `gait` trains with."""
        return self.weights | self.gait_weights.get(gait, {})

    def on_grid(self) -> RewardCfg:
        """These weights as the terrain grid trains with them: `grid_weights` added."""
        return replace(self, weights=self.weights | self.grid_weights)


def gait_label(gait: str, gaits: tuple[str, ...]) -> str:
    """The gait part of a run's name: the gait, or "gaits" for a gait-conditioned policy."""
    return "gaits" if gaits else gait


@dataclass
class EnvCfg:
    robot: str = "quadruped"
    """a built-in robot's id (see leglab.robots.ROBOTS), or the path of an MJCF/URDF file whose legs are detected"""
    robot_cfg: str | None = None
    """with a robot file: the override file `leglab robots inspect` wrote, edited (see leglab.robots.overrides)"""
    gait: str = "trot"
    """gait id (see leglab.core.gaits.GAITS)"""
    num_envs: int = 512
    """number of parallel worlds"""
    decimation: int = 4
    """physics steps per policy step; env dt = physics dt (5 ms) × decimation"""
    episode_s: float = 20.0
    """episode length before a time-out [s]"""
    max_tilt_cos: float = 0.5
    """terminate when the trunk's up-axis z falls below this (60° tilt)"""
    min_height: float = 0.12
    """terminate when the trunk falls below this height [m], for a robot standing 0.27 m tall (the default
    quadruped's); another robot's threshold scales with its standing height (`min_height_for`)"""
    friction: tuple[float, float] = (0.4, 1.25)
    """per-world foot friction range (domain randomisation); a terrain with its own friction overrides it"""
    terrain: str = "flat"
    """ground: a preset (flat, rock, moss, snow, sand, rough), a terrain type on its own at `terrain_level`, or
    'grid', the mixed grid of the level curriculum (see leglab.core.terrain)"""
    terrain_level: int | None = None
    """the level (0 .. grid.rows − 1) of a single terrain type; None: level 0, and the presets for flat/rough"""
    grid: GridCfg = field(default_factory=GridCfg)
    """the terrain grid's shape: levels, columns, type proportions, tile size"""
    curriculum: LevelCfg = field(default_factory=LevelCfg)
    """the level curriculum on the grid (terrain 'grid' only)"""
    dr: DRCfg = field(default_factory=DRCfg)
    """domain randomization (seed 002's Table 3), off unless dr.enabled"""
    height_scan: bool = False
    """the privileged observation also holds the ground's height under and around each foot (`--policy oracle`
    and `huwo` turn it on): what an oracle sees that a blind policy must infer"""
    height_map: bool = False
    """the actor (and so the critic) sees the ground's height on a 1.3 × 0.8 m grid of points around the trunk
    (14 × 9 at 0.1 m, 0.8 m ahead to 0.5 m behind): a perceptive policy, as seed 003's "sampling heights of the
    terrain" and legged_gym's measured heights; off, the policy walks blind"""
    seed: int = 0
    """random seed for resets and commands"""
    nthread: int = 0
    """physics threads; 0 uses all cores"""
    reference_start: bool = False
    """DeepMimic's reference state initialisation: a world reset in training starts in the reference pose at
    its random phase, its trunk moving at the commanded velocity (the mimic baseline's)"""
    reference_termination: float = 0.0
    """DeepMimic's early termination: end an episode when the joints stray this far from the reference (RMS
    over joints [rad]); 0 never (the mimic baseline's: 0.5)"""
    commands: CommandCfg = field(default_factory=CommandCfg)
    action: ActionCfg = field(default_factory=ActionCfg)
    rewards: RewardCfg = field(default_factory=RewardCfg)

    def min_height_for(self, base_height: float) -> float:
        """The fall height [m] for a robot whose trunk stands `base_height` [m] high."""
        return self.min_height * base_height / 0.27

    @property
    def gait_label(self) -> str:
        return gait_label(self.gait, self.commands.gaits)

    def validate(self) -> None:
        from ..robots import get_robot
        from .gaits import GAIT_TABLES, get_gait
        from .terrain import check_terrain

        legs = get_robot(self.robot, self.robot_cfg).num_feet
        for g in (self.gait, *self.commands.gaits):
            get_gait(g, legs)
        known = {g for table in GAIT_TABLES.values() for g in table}
        for name in ("gait_periods", "gait_strides", "gait_phase_leads"):
            for g in getattr(self.action, name) or {}:
                if g not in known:
                    raise ValueError(
                        f"{name} names an unknown gait {g!r}; valid gaits: {', '.join(sorted(known))}"
                    )
        for g, k in (self.action.gait_strides or {}).items():
            if not (math.isfinite(k) and k >= 0):
                raise ValueError(f"gait_strides[{g!r}] must be a finite gain ≥ 0, got {k}")
        for g, lead in self.action.gait_phase_leads.items():
            if not 0.0 <= lead < 1.0:
                raise ValueError(f"gait_phase_leads[{g!r}] must be in [0, 1) cycles, got {lead}")
        bad = {g: t for g, t in self.action.gait_periods.items() if not t > 0}
        if not self.action.period > 0 or bad:
            raise ValueError(f"gait periods must be positive [s], got {self.action.period} and {bad}")
        p = self.action.gait_change_phase
        if p is not None and not 0.0 <= p < 1.0:
            raise ValueError(f"gait_change_phase must be in [0, 1) [cycles] or None, got {p}")
        if not self.action.gait_change_cycles > 0:
            raise ValueError(f"gait_change_cycles must be positive, got {self.action.gait_change_cycles}")
        g = self.commands.gait_changes_from_steps
        if g is not None and g < 0:
            raise ValueError(f"gait_changes_from_steps must be >= 0 or None, got {g}")
        if not 0.0 <= self.commands.gait_change_share <= 1.0:
            raise ValueError(f"gait_change_share must be in [0, 1], got {self.commands.gait_change_share}")
        c = self.commands
        odd = {
            g: w
            for g, w in (c.gait_draw_weights or {}).items()
            if g not in c.gaits or not (w > 0 and math.isfinite(w))
        }
        if odd:
            raise ValueError(
                f"gait_draw_weights must give positive, finite odds to gaits of --gaits ({', '.join(c.gaits)}),"
                f" got {odd}"
            )
        check_terrain(self.terrain, self.terrain_level)
        if self.terrain_level is not None and not 0 <= self.terrain_level < self.grid.rows:
            raise ValueError(f"terrain_level must be in 0..{self.grid.rows - 1}, got {self.terrain_level}")
        self.grid.validate()
        self.curriculum.validate()
        self.dr.validate()
        if self.action.kind not in ACTIONS:
            raise ValueError(f"unknown action {self.action.kind!r}; valid actions: {', '.join(ACTIONS)}")
        if self.num_envs <= 0:
            raise ValueError(f"num_envs must be positive, got {self.num_envs}")

    def to_dict(self) -> dict:
        """The config as a run saves it, with the tables whose None depends on the gait set written out, so
        that a later change of those defaults does not change what a saved run loads as."""
        d = asdict(self)
        d["action"]["gait_strides"] = self.action.strides(bool(self.commands.gaits))
        d["commands"]["gait_draw_weights"] = self.commands.draw_weights()
        return d

    @staticmethod
    def from_dict(d: dict) -> EnvCfg:
        d = dict(d)
        # a run saved before late gait changes changed gaits with its command resamples, in every episode
        # and drew its gaits evenly
        saved = {"gait_changes_from_steps": None, "gait_change_share": 1.0, "gait_draw_weights": {}} | d.pop(
            "commands"
        )
        cmd = CommandCfg(**{k: tuple(v) if isinstance(v, list) else v for k, v in saved.items()})
        # a run saved before per-gait periods played every gait at `period`; one saved before strides and
        # phase leads had neither, one saved before per-gait strides had one gain for every gait, and one
        # saved before aligned changes moved each leg the shortest way alone
        act = ActionCfg(
            **(
                {
                    "gait_periods": {},
                    "stride": 0.0,
                    "phase_lead": 0.0,
                    "gait_phase_leads": {},
                    "gait_strides": {},
                    "gait_change_align": False,
                    "gait_change_phase": None,
                }
                | d.pop("action")
            )
        )
        if act.gait_strides is None and cmd.gaits:  # saved while None left the table to the defaults
            act.gait_strides = dict(STRIDES_SAVED_AS_NONE)
        rew = d.pop("rewards")
        # a run saved before reward params had its kernels' constants as fields
        old = {  # old field → (its parameter's name, the terms that read it)
            "tracking_sigma": ("sigma", ("track_lin_vel_xy_exp", "track_ang_vel_z_exp")),
            "air_time_target": ("target", ("feet_air_time",)),
            "foot_force_sigma": ("sigma", ("swing_foot_force",)),
            "foot_speed_sigma": ("sigma", ("stance_foot_speed",)),
        }
        params = rew.setdefault("params", {})
        for key, (param, terms) in old.items():
            if key in rew:
                v = rew.pop(key)
                for t in terms:
                    params.setdefault(t, {})[param] = v
        rew = RewardCfg(**rew)
        # a run saved before the terrain grid and domain randomization had neither
        grid = GridCfg(**d.pop("grid", {}))
        levels = LevelCfg(**d.pop("curriculum", {}))
        dr = DRCfg(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.pop("dr", {}).items()})
        d = {k: tuple(v) if isinstance(v, list) else v for k, v in d.items()}
        return EnvCfg(**d, commands=cmd, action=act, rewards=rew, grid=grid, curriculum=levels, dr=dr)
