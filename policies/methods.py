"""Learning methods compared in seed 000 and 001: instruction learning and two imitation baselines.

- `inl`: the instruction action q0 + a_ff(φ) + k_b·tanh(u) on the velocity-tracking rewards (seed 000);
- `mimic`: a joint action q0 + s·u rewarded only for tracking the same oscillator (seed 000's IML);
- `bc_curriculum`: a joint action, seed 001's rewards, and its 3-stage curriculum with behaviour cloning
  of a thigh-only harmonic oscillator in stage 1;
- `inl_fixed_start`: INL with seed 001's first-stage command schedule (0.5 m/s fixed for as many steps as
  its stage 1, then the whole command distribution): a control that separates the method from the schedule.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..core import imitation
from ..core.config import CommandCfg, EnvCfg
from .bc import BehaviourCloning, install

METHODS = ("inl", "mimic", "bc_curriculum", "inl_fixed_start")
IML_METHODS = ("mimic", "bc_curriculum")


def get_method(name: str) -> str:
    if name not in METHODS:
        raise ValueError(f"unknown method {name!r}; valid methods: {', '.join(METHODS)}")
    return name


def configure(method: str, cfg: EnvCfg) -> EnvCfg:
    """Set the action space and rewards of `method` on `cfg` (in place; returned for chaining)."""
    get_method(method)
    if method == "mimic":
        cfg.action.kind = "joint"
        cfg.rewards.weights = dict(imitation.MIMIC_WEIGHTS)
        # what DeepMimic gives imitation: start on the reference, stop when far from it
        cfg.reference_start = True
        cfg.reference_termination = imitation.MIMIC_TERMINATION_RAD
    elif method == "bc_curriculum":
        cfg.action.kind = "joint"
        cfg.rewards.weights = dict(imitation.BC_CURRICULUM_WEIGHTS)
    if method in IML_METHODS:
        cfg.rewards.gait_weights = {}  # their reward tables are whole: no per-gait additions
    return cfg


@dataclass
class Stage:
    name: str
    steps: float
    """the seed's length of this stage [env steps] (before scaling)"""
    bc_strength: float
    """weight of the behaviour-cloning loss (0 removes the demonstration)"""
    reward_scale: float
    """strength of the extrinsic reward"""
    commands: CommandCfg
    terrain: str


def _fixed_command() -> CommandCfg:
    fixed = CommandCfg(
        vx=(0.5, 0.5), vy=(0.0, 0.0), yaw=(0.0, 0.0), period_scale=(1.0, 1.0), amplitude_scale=(1.0, 1.0)
    )
    fixed.standing_fraction = 0.0
    return fixed


def _fixed_start_stages() -> list[Stage]:
    return [
        Stage("1: fixed command", 10e6, 0.0, 1.0, _fixed_command(), "flat"),
        Stage("2: the whole command distribution", 55e6, 0.0, 1.0, CommandCfg(), "flat"),
    ]


def _bc_curriculum_stages() -> list[Stage]:
    fixed = _fixed_command()
    speed = CommandCfg(vx=(0.0, 1.0), vy=(0.0, 0.0), yaw=(0.0, 0.0))
    return [
        Stage("1: flat, fixed command, BC", 10e6, 0.5, 0.1, fixed, "flat"),
        Stage("2: flat, dynamic speed, no demonstration", 25e6, 0.0, 1.0, speed, "flat"),
        # speed, walk direction (vy) and look direction (yaw rate) resampled every 10 s
        Stage("3: rough, speed and directions resampled", 30e6, 0.0, 1.0, CommandCfg(), "rough"),
    ]


@dataclass
class CurriculumCfg:
    scale: float = 1 / 20
    """our stage lengths = the seed's 10 M / 25 M / 30 M env steps × scale (1/20: 3.25 M in all)"""
    demo_amplitude: float = 0.25
    """A of the thigh oscillator x(t) = A cos(ωt) [rad]; ω = 2π / gait period"""
    stages: list[Stage] = field(default_factory=_bc_curriculum_stages)

    def boundaries(self) -> list[int]:
        """Env step at which each stage starts."""
        starts = np.concatenate([[0.0], np.cumsum([s.steps for s in self.stages])[:-1]]) * self.scale
        return [int(round(x)) for x in starts]

    def stage_at(self, steps: int) -> int:
        return int(np.searchsorted(self.boundaries(), steps, side="right") - 1)


def curriculum_for(method: str, scale: float = 1 / 20) -> CurriculumCfg | None:
    """The stage schedule a method trains under (None: a single stage)."""
    if method == "bc_curriculum":
        return CurriculumCfg(scale=scale)
    if method == "inl_fixed_start":
        return CurriculumCfg(scale=scale, stages=_fixed_start_stages())
    return None


class Curriculum:
    """Applies the stage for the env steps done so far; the Trainer calls it before every rollout."""

    def __init__(self, cfg: CurriculumCfg, env, alg):
        self.cfg, self.env, self.alg = cfg, env, alg
        self.stage = -1
        self.history: list[tuple[int, int]] = []
        """(env steps, stage index) at every switch"""
        joint_scale, robot = env.cfg.action.joint_scale, env.robot
        cos_phase = env.obs_slice("phase_cos")
        self.bc = BehaviourCloning(
            lambda obs: imitation.oscillator_demo(
                obs, cos_phase, robot.swing_joints, robot.num_joints, cfg.demo_amplitude, joint_scale
            ),
            0.0,
        )

    def update(self, steps: int) -> bool:
        """Switch to the stage of `steps`; True when it changed."""
        k = self.cfg.stage_at(steps)
        if k == self.stage:
            return False
        s = self.cfg.stages[k]
        env = self.env
        env.cfg.rewards.scale = s.reward_scale
        env.command.cfg = s.commands
        env.cfg.commands = s.commands
        self.bc.strength = s.bc_strength
        install(self.alg, self.bc if s.bc_strength > 0 else None)
        if env.cfg.terrain != s.terrain:
            env.set_terrain(s.terrain)
        env.command.sample(np.arange(env.num_envs))
        self.stage = k
        self.history.append((steps, k))
        return True
