"""`leglab report`: the reports that train, evaluate and write reports/<name>/."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import tyro

from ..core.config import ActionCfg, EnvCfg

ARGV: list[str] = []
"""the arguments of the running command (a report records the command that made it)"""


@dataclass
class Report:
    """Write a report: `leglab report gaits` trains and compares INL and two IML baselines (reports/gaits/);
    `leglab report terrain` trains the INL trot on the terrain grid with the level curriculum and DR, and
    evaluates it on every terrain type (reports/terrain/); `leglab report bennett` trains seed 003's Bennett
    quadruped and writes its flat target, its top speed on rough ground and its Fig. 14 (reports/bennett/);
    `leglab report huwo` trains seed 002's comparison set (mlp, lstm, window, huwo, oracle and huwo's three
    ablations) for one budget each on the terrain grid and writes its Fig. 4, 5, 6 and 10 (reports/huwo/)."""

    name: tyro.conf.Positional[Literal["gaits", "terrain", "bennett", "huwo"]]
    quick: bool = False
    """a smoke-sized budget that finishes within 10 minutes on 2 cores (gaits: 1 seed, 40 iterations × 128
    worlds; terrain: 6 iterations × 128 worlds, levels 0 and 9)"""
    env_steps: int | None = None
    """terrain, bennett, huwo: the training budget in env steps (default 20 M, the issues' target; huwo: 1 M per
    method)"""
    seed: int = 0
    """terrain, bennett: the training seed"""
    seeds: int | None = None
    """seeds per method on trot (default 3; --quick 1)"""
    out: Path | None = None
    """default reports/<name>"""
    runs: Path | None = None
    """where the report's training runs live (default runs/report_<name>, or runs/report_<name>_quick)"""
    iterations: int | None = None
    """override the PPO iterations per run"""
    num_envs: int | None = None
    """override the worlds per run"""
    gaits: tuple[str, ...] | None = None
    """only these gaits (trot is always needed)"""
    methods: tuple[str, ...] | None = None
    """only these methods: inl, mimic, bc_curriculum, inl_fixed_start (gaits); mlp, lstm, window, huwo, oracle,
    huwo_no_estimator, huwo_no_regression, huwo_no_wm (huwo)"""
    robot: str = "quadruped"
    """huwo: the robot every method trains, a built-in (`leglab robots`) or an MJCF/URDF file; it walks its
    default gait (trot, or walk without one)"""
    table1: bool = False
    """huwo: the transformers at Table 1's sizes (128 wide, 4 blocks) instead of the report's 64 × 2"""
    iml_factor: int = 1
    """train the IML baselines this many times INL's iterations (a ratio up to it can then be measured)"""
    iml_seeds: int | None = None
    """seeds per IML baseline (default: --seeds); fewer fit their longer runs into one session"""
    gait_factor: int | None = None
    """train the gaits other than trot this many times trot's iterations (default 2; --quick 1)"""
    blind: bool = False
    """terrain: train and evaluate a blind policy (no height map in its observation)"""
    conditioned_factor: int | None = None
    """train the gait-conditioned policy (one for every gait) this many times trot's iterations (default 6;
    --quick 1)"""

    def __call__(self) -> None:
        from .outputs.report import ReportPlan, command_line, run_report

        if self.blind and self.name != "terrain":
            raise ValueError(f"--blind applies to `report terrain`, not `report {self.name}`")
        if self.robot != "quadruped" and self.name != "huwo":
            raise ValueError(f"--robot applies to `report huwo`; `report {self.name}` has its own robot")
        out = self.out or Path("reports") / self.name
        runs = self.runs or Path("runs") / (
            f"report_{self.name}_quick" if self.quick else f"report_{self.name}"
        )
        if self.name == "bennett":
            from .bench.throughput import limit_sps
            from .outputs.bennett_report import BennettPlan, run_bennett_report

            plan = BennettPlan.make(self.quick, self.env_steps, self.num_envs, self.seed)
            lim = limit_sps("bennett", plan.num_envs, EnvCfg.decimation, 3.0, bound=ActionCfg.bound)
            run_bennett_report(plan, out, runs, command_line(ARGV), lim)
            return
        if self.name == "huwo":
            from .bench.throughput import limit_sps
            from .outputs.huwo_report import HuwoPlan, run_huwo_report

            plan = HuwoPlan.make(
                self.quick, self.env_steps, self.num_envs, self.seed, self.methods, self.table1, self.robot
            )
            lim = limit_sps(plan.robot, plan.num_envs, EnvCfg.decimation, 3.0, bound=ActionCfg.bound)
            run_huwo_report(plan, out, runs, command_line(ARGV), lim)
            return
        if self.name == "terrain":
            from .bench.throughput import limit_sps
            from .outputs.terrain_report import TerrainPlan, run_terrain_report

            plan = TerrainPlan.make(self.quick, self.env_steps, self.num_envs, self.seed, self.blind)
            lim = limit_sps("quadruped", plan.num_envs, EnvCfg.decimation, 3.0, bound=ActionCfg.bound)
            run_terrain_report(plan, out, runs, command_line(ARGV), lim)
            return
        plan = ReportPlan.make(
            self.quick,
            self.seeds,
            self.iterations,
            self.num_envs,
            self.gaits,
            self.methods,
            self.iml_factor,
            self.gait_factor,
            self.conditioned_factor,
            self.iml_seeds,
        )
        run_report(plan, out, runs, command_line(ARGV), self.quick)
