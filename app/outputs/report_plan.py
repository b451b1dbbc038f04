"""What `leglab report gaits` trains: its plan (seeds, budgets, factors), the runs it makes of it, and the
commands and factors it judges them by."""

from __future__ import annotations

from dataclasses import dataclass

from ...core.config import gait_label
from ...core.gaits import GAIT_NAMES, get_gait
from ...policies.evaluate import EvalCommand
from ...policies.methods import IML_METHODS, METHODS, get_method
from ...policies.ppo_cfg import PPOCfg

ROLLOUT = PPOCfg().num_steps_per_env
"""env steps per world per PPO iteration"""

GAITS = tuple(g for g in GAIT_NAMES if g != "stand")
"""the quadruped gait set of seed 000 (stand is not a gait to learn)"""
CONDITIONED_SCHEDULE = (0.4, 0.85)
"""the gait-conditioned run's command resamples and its gait changes within episodes start at these
fractions of its budget: `CommandCfg`'s 8 M and 17 M, which its defaults set for a 20 M run"""
SWITCH_EVERY_S = 2.0
"""the gait-conditioned policy's switching check changes every world's gait this often [s]"""
PERIODS = (0.5, 0.88, 1.26, 1.4)
AMPLITUDES = (0.7, 0.88, 2.08, 4.0)
"""seed 000's motion-adaption factors"""
TEST_TERRAINS = ("flat", "rock", "moss", "snow", "sand")
BC_CURRICULUM_STEPS = 65e6
TRAIN_SHARE = 0.3
"""a report's runs train at about this × the physics limit on 2 cores (0.22-0.33 at 256 worlds in CI runs,
about 0.5 at 512): the first guess of how long they take, before the runs themselves say"""


@dataclass
class ReportPlan:
    seeds: int
    """seeds per method on trot (the other gaits use seed 0 only)"""
    iterations: int
    """PPO iterations per run; env steps = iterations × ROLLOUT × num_envs"""
    num_envs: int
    save_interval: int
    """iterations between checkpoints: the resolution of the vx-error learning curves"""
    gaits: tuple[str, ...]
    methods: tuple[str, ...]
    curve_envs: int
    """worlds per learning-curve evaluation"""
    curve_seconds: float
    eval_envs: int
    """worlds per adaption and terrain evaluation"""
    eval_seconds: float
    iml_factor: int = 1
    """the IML runs train this many times INL's iterations, so that a ratio up to it can be measured"""
    iml_seeds: int | None = None
    """seeds per IML baseline on trot (None: `seeds`); fewer fit their longer runs into one session"""
    conditioned_factor: int = 1
    """the gait-conditioned policy (one policy for every gait of the set) trains this many times trot's
    iterations"""
    gait_factor: int = 1
    """the gaits other than trot train this many times its iterations (pace stood still at 3 M steps and
    walked at 6 M: vx 0.10 vs 0.41 m/s under a 0.5 m/s command)"""

    @property
    def steps_per_run(self) -> int:
        return self.iterations * ROLLOUT * self.num_envs

    def seeds_of(self, method: str) -> int:
        return self.iml_seeds if method in IML_METHODS and self.iml_seeds is not None else self.seeds

    def iterations_of(self, method: str) -> int:
        return self.iterations * (self.iml_factor if method in IML_METHODS else 1)

    def budget_of(self, method: str) -> int:
        """A trot run's budget of `method` [env steps]."""
        return self.iterations_of(method) * ROLLOUT * self.num_envs

    @staticmethod
    def make(
        quick: bool,
        seeds: int | None,
        iterations: int | None,
        num_envs: int | None,
        gaits: tuple[str, ...] | None,
        methods: tuple[str, ...] | None,
        iml_factor: int = 1,
        gait_factor: int | None = None,
        conditioned_factor: int | None = None,
        iml_seeds: int | None = None,
    ) -> ReportPlan:
        if quick:
            # evaluations of 3 s (1 s warm-up, 2 s measured), as the terrain report's quick form: most of this
            # form's time went to its 60-odd evaluations
            plan = ReportPlan(1, 40, 128, 5, GAITS, METHODS, 16, 3.0, 16, 3.0)
        else:
            plan = ReportPlan(
                3, 250, 512, 10, GAITS, METHODS, 32, 6.0, 32, 10.0, conditioned_factor=6, gait_factor=2
            )
        plan.iml_factor = iml_factor
        if gait_factor is not None:
            plan.gait_factor = gait_factor
        if conditioned_factor is not None:
            plan.conditioned_factor = conditioned_factor
        for flag, v in (
            ("iml-factor", plan.iml_factor),
            ("gait-factor", plan.gait_factor),
            ("conditioned-factor", plan.conditioned_factor),
        ):
            if v < 1:
                raise ValueError(f"--{flag} must be at least 1, got {v}")
        if seeds is not None:
            plan.seeds = seeds
        if iml_seeds is not None:
            if iml_seeds <= 0:
                raise ValueError(f"--iml-seeds must be positive, got {iml_seeds}")
            plan.iml_seeds = iml_seeds
        if iterations is not None:
            plan.iterations = iterations
            plan.save_interval = max(1, min(plan.save_interval, iterations // 4))
        if num_envs is not None:
            plan.num_envs = num_envs
        plan.gaits = tuple(get_gait(g).name for g in gaits) if gaits else plan.gaits
        plan.methods = tuple(get_method(m) for m in methods) if methods else plan.methods
        for name, v in (("seeds", plan.seeds), ("iterations", plan.iterations), ("num_envs", plan.num_envs)):
            if v <= 0:
                raise ValueError(f"--{name.replace('_', '-')} must be positive, got {v}")
        if "trot" not in plan.gaits:
            raise ValueError("the report compares methods on trot: --gaits must include trot")
        return plan


@dataclass(frozen=True)
class RunSpec:
    method: str
    gait: str
    seed: int
    iterations: int
    factor: int = 1
    """its budget over the plan's INL budget (part of its name: a longer run is another run)"""
    gaits: tuple[str, ...] = ()
    """a gait-conditioned run's gaits, drawn per world; its learning curve is judged at `gait`"""

    @property
    def name(self) -> str:
        return f"{self.method}_{gait_label(self.gait, self.gaits)}_s{self.seed}" + (
            f"_x{self.factor}" if self.factor > 1 else ""
        )


def target_command(gait: str) -> EvalCommand:
    """The command a gait is judged under: 0.5 m/s forward, stepping in place at 0 m/s."""
    return EvalCommand(vx=0.0 if gait == "step" else 0.5, gait=gait)


def plan_runs(plan: ReportPlan) -> list[RunSpec]:
    def spec(m: str, g: str, s: int) -> RunSpec:
        return RunSpec(m, g, s, plan.iterations_of(m), plan.iml_factor if m in IML_METHODS else 1)

    runs = [spec(m, "trot", s) for m in plan.methods for s in range(plan.seeds_of(m))]
    k = plan.gait_factor
    runs += [
        RunSpec("inl", g, 0, plan.iterations * k, k)
        for g in plan.gaits
        if g != "trot" and "inl" in plan.methods
    ]
    if "inl" in plan.methods and len(plan.gaits) > 1:
        k = plan.conditioned_factor
        runs.append(RunSpec("inl", "trot", 0, plan.iterations * k, k, gaits=plan.gaits))
    return runs
