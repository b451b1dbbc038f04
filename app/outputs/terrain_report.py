"""`leglab report terrain`: the INL trot trained on the mixed grid with the level curriculum and domain
randomization, then evaluated on every terrain type at chosen levels (reports/terrain/).

The training run lives in its own folder and is reused: a run that already holds the budget is not
retrained, and an interrupted one resumes. Levels over steps come from the run's levels.jsonl.
"""

from __future__ import annotations

import json
import os
import platform
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...core.config import EnvCfg
from ...core.terrain import TYPES
from ...core.terrain.levels import LevelCfg
from ...policies.checkpoints import latest_checkpoint, list_checkpoints
from ...policies.evaluate import EvalCommand, evaluate
from ...policies.ppo_cfg import PPOCfg
from ...policies.train import Trainer
from .report import EvalCache

TARGET_LEVEL = 5.0
"""the issue's target: mean level ≥ 5 of 10 …"""
TARGET_STEPS = 20_000_000
"""… within this many env steps"""
TARGET_SURVIVAL = 0.9
"""survival on each type at level 3"""
# seed 003 (§ V): 4096 robots × 2000 iterations (legged_gym's 24 steps each: ~197 M env steps) end at level
# 5, after a dip near iteration 150-250 (~15-25 M); read from its text, not its figure
SEED003_POINTS = [(4096 * 24 * 2000, 5.0)]
SEED003_DIP = (4096 * 24 * 150, 4096 * 24 * 250)


@dataclass
class TerrainPlan:
    env_steps: int = TARGET_STEPS
    num_envs: int = 512
    seed: int = 0
    levels: tuple[int, ...] = (0, 3, 6, 9)
    """levels each type is evaluated at"""
    eval_worlds: int = 32
    eval_seconds: float = 10.0
    vx: float = 0.5
    """the evaluation command [m/s]"""
    height_map: bool = True
    """the policy sees the ground around its trunk (seed 003's observation holds terrain samples); False: blind"""

    @staticmethod
    def make(
        quick: bool, env_steps: int | None, num_envs: int | None, seed: int, blind: bool = False
    ) -> TerrainPlan:
        if quick:  # CI: a few iterations, the ends of the level range, short evaluations
            p = TerrainPlan(
                env_steps=6 * PPOCfg().num_steps_per_env * 128, num_envs=128, seed=seed, levels=(0, 9)
            )
            p.eval_worlds = 8
            p.eval_seconds = 3.0
        else:
            p = TerrainPlan(seed=seed)
        check_budget(env_steps, num_envs)
        p.height_map = not blind
        p.env_steps = env_steps or p.env_steps
        if num_envs is not None:
            p.num_envs = num_envs
            if quick and env_steps is None:  # still six iterations
                p.env_steps = 6 * PPOCfg().num_steps_per_env * num_envs
        return p


def check_budget(env_steps: int | None, num_envs: int | None) -> None:
    """A report's --env-steps and --num-envs, when given, must be positive."""
    for flag, v in (("--env-steps", env_steps), ("--num-envs", num_envs)):
        if v is not None and v <= 0:
            raise ValueError(f"{flag} must be positive, got {v}")


def grid_dr_cfg(num_envs: int, seed: int) -> EnvCfg:
    """The rough-ground task the reports train on: the mixed grid, the fair level curriculum, DR."""
    cfg = EnvCfg(num_envs=num_envs, seed=seed, terrain="grid", curriculum=LevelCfg.fair())
    cfg.dr.enabled = True
    return cfg


def train_cfg(plan: TerrainPlan) -> EnvCfg:
    cfg = grid_dr_cfg(plan.num_envs, plan.seed)
    cfg.height_map = plan.height_map
    return cfg


def run_name(plan: TerrainPlan) -> str:
    return f"inl_trot_grid_dr{'_map' if plan.height_map else ''}_s{plan.seed}"


def train(plan: TerrainPlan, run_dir: Path) -> float:
    """Train (or resume) the curriculum run up to the plan's env steps; the wall time it took now [s]."""
    t0 = time.perf_counter()
    trainer = Trainer(train_cfg(plan), PPOCfg(), run_dir, resume=True)
    if trainer.holds(plan.env_steps):
        done = trainer.steps_done(trainer.runner.current_learning_iteration)
        print(f"reusing {run_dir} ({done} env steps)", flush=True)
        return 0.0
    print(f"training the INL trot on the terrain grid with DR → {run_dir}", flush=True)
    trainer.run(env_steps=plan.env_steps)
    return time.perf_counter() - t0


def level_curve(run_dir: Path) -> list[dict]:
    path = run_dir / "levels.jsonl"
    rows = (
        [json.loads(line) for line in path.read_text().splitlines() if line.strip()] if path.exists() else []
    )
    return [
        {"env_steps": r["env_steps"], "mean_level": r["mean_level"], "by_type": r["mean_level_by_type"]}
        for r in rows
    ]


def steps_to_level(curve: list[dict], level: float) -> int | None:
    return next((r["env_steps"] for r in curve if r["mean_level"] >= level), None)


GRID_KEYS = ("survival", "vx_error", "yaw_error", "contact_match", "walked_m", "climbed_m")
"""what the report keeps of each type × level evaluation"""


def evaluate_grid(plan: TerrainPlan, run_dir: Path) -> dict[str, dict[str, dict]]:
    """Each type at each of the plan's levels, from the run's latest checkpoint. The evaluations are kept in
    the run's evals.json, keyed by checkpoint and settings: a report written again from the same run reuses
    them, and a run trained further is evaluated afresh."""
    ckpt = latest_checkpoint(run_dir)
    cache = EvalCache(run_dir)
    out: dict[str, dict[str, dict]] = {}
    for kind in TYPES:
        out[kind] = {}
        for level in plan.levels:
            cmd = EvalCommand(vx=plan.vx, terrain=kind, level=level, dr=True)
            key = (
                f"{ckpt.name}/{kind}/{level}/vx {plan.vx}/{plan.eval_seconds} s/{plan.eval_worlds} worlds/dr"
            )

            def run(c=cmd) -> dict:
                r = evaluate(run_dir, c, plan.eval_seconds, plan.eval_worlds, checkpoint=ckpt)
                return {k: r[k] for k in GRID_KEYS}

            r = out[kind][str(level)] = cache.get(key, run)
            print(
                f"  {kind:12s} level {level}: survival {r['survival']:.2f}, vx error {r['vx_error']:.3f},"
                f" walked {r['walked_m']:.2f} m, climbed {r['climbed_m']:.2f} m (medians)",
                flush=True,
            )
    return out


def run_terrain_report(plan: TerrainPlan, out: Path, runs: Path, command: str, limit_sps: float) -> dict:
    run_dir = runs / run_name(plan)
    train_s = train(plan, run_dir)
    if not list_checkpoints(run_dir):
        raise RuntimeError(f"{run_dir} holds no checkpoint after training")
    curve = level_curve(run_dir)
    print("evaluating every terrain type", flush=True)
    per_terrain = evaluate_grid(plan, run_dir)
    at3 = {k: v["3"]["survival"] for k, v in per_terrain.items() if "3" in v}
    reached = steps_to_level(curve, TARGET_LEVEL)
    summary = {
        "command": command,
        "plan": plan.__dict__ | {"levels": list(plan.levels)},
        "machine": {"processor": processor(), "limit_sps": limit_sps},
        "train_wall_s_this_call": train_s,
        "env_steps": curve[-1]["env_steps"] if curve else 0,
        "mean_level_by_steps": [[r["env_steps"], r["mean_level"]] for r in curve],
        "mean_level_by_type_final": curve[-1]["by_type"] if curve else {},
        "final_mean_level": curve[-1]["mean_level"] if curve else None,
        "mean_level_at_target_steps": next(
            (r["mean_level"] for r in reversed(curve) if r["env_steps"] <= TARGET_STEPS), None
        ),
        "max_mean_level": max((r["mean_level"] for r in curve), default=None),
        "steps_to_mean_level_5": reached,
        "meets_level_target": reached is not None and reached <= TARGET_STEPS,
        "survival_at_level_3": at3,
        "meets_survival_target": bool(at3) and all(v >= TARGET_SURVIVAL for v in at3.values()),
        "per_terrain": per_terrain,
        "seed003_reference": {
            "level_5_at_env_steps": SEED003_POINTS[0][0],
            "dip_env_steps": list(SEED003_DIP),
        },
    }
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    plot_levels(summary, curve, out / "levels.png")
    (out / "README.md").write_text(readme(summary))
    print(f"wrote {out}/README.md, summary.json and levels.png", flush=True)
    return summary


def processor() -> str:
    """The CPU's model name (Linux), else what `platform` knows."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip() + f", {os.cpu_count()} cores"
    except OSError:
        pass
    return platform.processor() or platform.machine()


def plot_levels(summary: dict, curve: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(12, 4.2))
    steps = np.array([r["env_steps"] for r in curve], float) / 1e6
    a.plot(steps, [r["mean_level"] for r in curve], label="leglab: INL trot, grid + DR (mean of all worlds)")
    ref = np.array(SEED003_POINTS, float)
    a.plot(ref[:, 0] / 1e6, ref[:, 1], "k*", ms=12, label="seed 003: level 5 after ~197 M (its text)")
    a.axvspan(
        SEED003_DIP[0] / 1e6, SEED003_DIP[1] / 1e6, color="k", alpha=0.08, label="seed 003: its levels' dip"
    )
    a.axhline(TARGET_LEVEL, color="grey", lw=0.8)
    a.axvline(TARGET_STEPS / 1e6, color="grey", lw=0.8)
    a.set_xscale("symlog", linthresh=1.0)
    a.set_xlim(0.0, SEED003_POINTS[0][0] / 1e6 * 1.4)
    a.set_xlabel("env steps [M]")
    a.set_ylabel("mean terrain level (0-9)")
    a.legend(fontsize=8)
    for kind in curve[-1]["by_type"] if curve else []:
        b.plot(steps, [r["by_type"].get(kind, np.nan) for r in curve], label=kind)
    b.set_xlabel("env steps [M]")
    b.set_ylabel("mean level per terrain type")
    b.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _f(x, nd=2) -> str:
    return "–" if x is None or (isinstance(x, float) and not np.isfinite(x)) else f"{x:.{nd}f}"


def survival_line(s: dict) -> str:
    at3 = s["survival_at_level_3"]
    if not at3:
        return f"not evaluated (levels {', '.join(map(str, s['plan']['levels']))})."
    if s["meets_survival_target"]:
        return f"met (lowest {min(at3.values()):.2f})."
    low = [f"{k} {v:.2f}" for k, v in at3.items() if v < TARGET_SURVIVAL]
    return "**not met** on " + ", ".join(low) + "."


def readme(s: dict) -> str:
    plan, lim = s["plan"], s["machine"]["limit_sps"]
    reached = s["steps_to_mean_level_5"]
    lines = [
        "# Rough ground: the INL trot on the terrain grid",
        "",
        f"Made by `{s['command']}` on {s['machine']['processor']} (physics limit {lim:.0f} env steps/s, flat, "
        "measured at the report's start).",
        "",
        f"- Training: {plan['num_envs']} worlds, seed {plan['seed']}, the mixed grid (10 levels × 20 columns of "
        "8 m tiles), the level curriculum with its four fixes (`--curriculum fair`), heading commands and "
        f"domain randomization on; {s['env_steps'] / 1e6:.2f} M env steps.",
        "- Observation: "
        + (
            "the policy sees a height map of the ground around its trunk (`--height-map`: 14 × 9 points, 1.3 × "
            "0.8 m, as seed 003's observation holds terrain samples); `--blind` trains without it."
            if plan.get("height_map", False)
            else "blind (`--blind`): proprioception only, no height map."
        ),
        f"- Mean level: {_f(s['mean_level_at_target_steps'])} at {TARGET_STEPS / 1e6:.0f} M env steps, "
        f"{_f(s['final_mean_level'])} at the end (highest {_f(s['max_mean_level'])}); the target "
        f"is ≥ {TARGET_LEVEL:.0f} within {TARGET_STEPS / 1e6:.0f} M env steps: "
        + (f"reached at {reached / 1e6:.2f} M." if reached else "**not reached**."),
        "- Survival at level 3 (target ≥ 0.9 on every type): " + survival_line(s),
        "",
        "![levels](levels.png)",
        "",
        f"## Survival and vx error per type and level ({plan['eval_worlds']} worlds × {plan['eval_seconds']:.0f} s at "
        f"vx {plan['vx']} m/s, DR on, `leglab eval --terrain TYPE --level L --dr`)",
        "",
        "| type | " + " | ".join(f"level {lv}" for lv in plan["levels"]) + " |",
        "|---" * (len(plan["levels"]) + 1) + "|",
    ]
    for kind, row in s["per_terrain"].items():
        cells = [
            f"{_f(row[str(lv)]['survival'])} / {_f(row[str(lv)]['vx_error'], 3)}" for lv in plan["levels"]
        ]
        lines.append(f"| {kind} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "Cells are survival / vx error [m/s].",
        "",
        "Seed 003 gives its level curve only as a figure; the plot marks what its text states: level 5 after "
        "2000 iterations of 4096 robots (about 197 M env steps) and the dip near iterations 150-250 (shaded). "
        "Seed 002's Fig. 4 gives no numbers in its text and is not drawn.",
    ]
    return "\n".join(lines) + "\n"
