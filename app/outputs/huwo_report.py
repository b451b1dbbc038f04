"""`leglab report huwo`: seed 002's comparison of policies with memory (reports/huwo/).

Every method trains one robot's INL gait (the quadruped's trot by default, `--robot` for another) on the
terrain grid with the fair level curriculum and domain randomization, for the same env-step budget, its
critic seeing the privileged state and the height scan (asymmetric actor-critic for all). Then:
- Fig. 4: terrain level and mean reward over env steps;
- Fig. 5: a sinusoidal vx command (0 → 1 m/s, period 10 s) on plane, slope, stairs and discrete ground,
  actual vs commanded, and the per-world vx error as box plots;
- Fig. 6: six of the actor's latent units (HuWo's z_t) over a plane → slope → plane course;
- Fig. 10: HuWo's ablations (without the estimator, the regression, both).
Runs live in their own folders and are reused: a run that holds the budget is not retrained, an interrupted
one resumes.
"""

from __future__ import annotations

import csv
import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ...core.config import EnvCfg
from ...core.gaits import default_gait
from ...policies.checkpoints import latest_checkpoint, list_checkpoints
from ...policies.evaluate import EvalCommand, fixed_command_env
from ...policies.policy import LatentTap
from ...policies.ppo_cfg import PPOCfg
from ...policies.train import Trainer
from ...robots import get_robot
from .report import EvalCache
from .terrain_report import check_budget, grid_dr_cfg, level_curve, processor

METHODS: dict[str, dict] = {
    "mlp": {"policy": "mlp"},
    "lstm": {"policy": "lstm"},
    "window": {"policy": "window"},
    "huwo": {"policy": "huwo"},
    "oracle": {"policy": "oracle"},
    "huwo_no_estimator": {"policy": "huwo", "estimator": False},
    "huwo_no_regression": {"policy": "huwo", "regression": False},
    "huwo_no_wm": {"policy": "huwo", "estimator": False, "regression": False},
}
"""the comparison set of seed 002 §4.1 (Bert is `window`); the last three are Fig. 10's ablations"""
COMPARISON = ("mlp", "lstm", "window", "huwo", "oracle")
TERRAINS = {"plane": "flat", "slope": "slope_up", "stairs": "stairs_up", "discrete": "obstacles"}
"""Fig. 5's grounds: our terrain type for each"""
CPU_SIZES = {"memory_dim": 64, "blocks": 2, "heads": 4, "memory": 8}
"""the transformers' sizes in the report: half Table 1's width and blocks, so that every method trains in
one session on 2 cores (`--table1` uses Table 1's 128 × 4)"""


@dataclass
class HuwoPlan:
    robot: str = "quadruped"
    """the robot every method trains: a built-in name or an MJCF/URDF file; it walks its default gait (trot,
    or walk without one)"""
    env_steps: int = 1_000_000
    """training budget per method [env steps], the same for every method"""
    num_envs: int = 512
    seed: int = 0
    methods: tuple[str, ...] = ("mlp", "lstm", "oracle", "huwo", "window", *list(METHODS)[5:])
    """trained in this order: the comparison set first, then the ablations"""
    sizes: dict[str, int] = field(default_factory=lambda: dict(CPU_SIZES))
    level: int = 2
    """the level (0-9) of the slope, stairs and discrete grounds in Fig. 5 and 6"""
    eval_worlds: int = 16
    eval_seconds: float = 20.0
    """two periods of the sinusoid"""
    period_s: float = 10.0
    course_vx: float = 0.6
    course_seconds: float = 16.0

    @staticmethod
    def make(
        quick: bool,
        env_steps: int | None,
        num_envs: int | None,
        seed: int,
        methods,
        table1: bool,
        robot: str = "quadruped",
    ):
        get_robot(robot)  # an unknown name lists the valid ones before anything trains
        p = HuwoPlan(robot=robot, seed=seed)
        if quick:  # CI: a few iterations of tiny models, short evaluations
            p = HuwoPlan(
                robot=robot, env_steps=3 * 24 * 64, num_envs=64, seed=seed, eval_worlds=2, eval_seconds=2.0
            )
            p.sizes = {"memory_dim": 16, "blocks": 1, "heads": 2, "memory": 4}
            p.course_seconds = 2.0
        if table1:
            p.sizes = {"memory_dim": 128, "blocks": 4, "heads": 4, "memory": 8}
        check_budget(env_steps, num_envs)
        p.env_steps, p.num_envs = env_steps or p.env_steps, num_envs or p.num_envs
        if methods:
            unknown = [m for m in methods if m not in METHODS]
            if unknown:
                raise ValueError(f"unknown method {unknown[0]!r}; methods: {', '.join(METHODS)}")
            p.methods = tuple(methods)
        return p

    def ppo(self, method: str) -> PPOCfg:
        return PPOCfg.for_policy(**METHODS[method], **self.sizes)


def train_cfg(plan: HuwoPlan) -> EnvCfg:
    cfg = grid_dr_cfg(plan.num_envs, plan.seed)
    cfg.robot, cfg.gait = plan.robot, default_gait(get_robot(plan.robot).num_feet)
    cfg.height_scan = True  # every critic sees the ground; only the oracle's actor does
    return cfg


def train(plan: HuwoPlan, method: str, run_dir: Path) -> dict:
    """Train (or resume) one method up to the budget; its wall time now and training speed."""
    t0 = time.perf_counter()
    trainer = Trainer(train_cfg(plan), plan.ppo(method), run_dir, resume=True, quiet=True)
    if trainer.holds(plan.env_steps):
        done = trainer.steps_done(trainer.runner.current_learning_iteration)
        print(f"reusing {run_dir} ({done} env steps)", flush=True)
        return {"train_wall_s_this_call": 0.0}
    print(f"training {method} for {plan.env_steps} env steps → {run_dir}", flush=True)
    every = max(1, plan.env_steps // (trainer.ppo.num_steps_per_env * plan.num_envs) // 10)
    trainer.listeners.append(
        lambda s: (
            s.iteration % every == 0
            and print(
                f"  {method} it {s.iteration}: reward {s.mean_reward:.2f}, {s.steps_per_s:.0f} steps/s",
                flush=True,
            )
        )
    )
    trainer.run(env_steps=plan.env_steps)
    return {"train_wall_s_this_call": time.perf_counter() - t0}


def reward_curve(run_dir: Path) -> list[tuple[int, float, float]]:
    """(env steps, mean episode reward, steps/s) per iteration, from progress.csv."""
    path = run_dir / "progress.csv"
    if not path.exists():
        return []
    with path.open() as f:
        return [
            (int(r["env_steps"]), float(r["mean_reward"]), float(r["steps_per_s"])) for r in csv.DictReader(f)
        ]


def sinusoid(plan: HuwoPlan, run_dir: Path, kind: str, level: int | None) -> dict:
    """vx(t) = 0.5 (1 − cos 2πt/T): actual vs commanded on one ground; per-world mean |error| of the alive
    worlds after the first second, and world 0's traces."""
    cmd = EvalCommand(vx=0.0, terrain=kind, level=level, dr=True)  # as the methods trained
    env, policy, obs = fixed_command_env(run_dir, cmd, plan.eval_worlds, plan.eval_seconds)
    n, steps = plan.eval_worlds, int(round(plan.eval_seconds / env.dt))
    alive, err, counted = np.ones(n, bool), np.zeros(n), np.zeros(n)
    trace = []
    for k in range(steps):
        t = k * env.dt
        env.command.apply(np.arange(n), "vx", float(0.5 * (1 - np.cos(2 * np.pi * t / plan.period_s))))
        obs, _, done, _ = env.step(policy(obs))
        policy.reset(done)
        alive &= ~env.terminated
        vx, c = env.base_lin_vel[:, 0], env.cmd[:, 0]
        trace.append((t, float(c[0]), float(vx[0])))
        if t >= 1.0:
            err[alive] += np.abs(vx - c)[alive]
            counted[alive] += 1
    per_world = (err / np.maximum(counted, 1))[counted > 0]
    return {
        "vx_errors": per_world.tolist(),
        "vx_error_median": float(np.median(per_world)) if per_world.size else float("nan"),
        "survival": float(alive.mean()),
        "trace": trace,
    }


def neuron_course(plan: HuwoPlan, run_dir: Path) -> dict:
    """One world walks from a slope tile's flat centre up its slope and over onto the next tile: the actor's
    latent units and whether the ground under the trunk is sloped, per step."""
    cmd = EvalCommand(vx=plan.course_vx, terrain="slope_up", level=max(plan.level, 3), dr=True)
    env, policy, obs = fixed_command_env(run_dir, cmd, 1, plan.course_seconds)
    tap = LatentTap(1)
    tap.attach(policy.actor)
    t, units, sloped, x = [], [], [], []
    for k in range(int(round(plan.course_seconds / env.dt))):
        obs, _, done, _ = env.step(policy(obs))
        policy.reset(done)
        if env.terminated[0] or tap.latest is None:
            break
        xy = env.sim.qpos[0, :2]
        h = env.grid.height_at(np.array([xy + d for d in ((0.05, 0), (-0.05, 0), (0, 0.05), (0, -0.05))]))
        grad = np.hypot(h[0] - h[1], h[2] - h[3]) / 0.1
        t.append(k * env.dt)
        units.append(tap.latest[0].copy())
        sloped.append(bool(grad > 0.02))
        x.append(float(np.hypot(*(xy - env.ground.origin[0, :2]))))
    lat = np.array(units) if units else np.zeros((0, 1))
    pick = np.sort(np.argsort(lat.var(axis=0))[::-1][:6]) if len(lat) else np.zeros(0, int)
    return {
        "t": t,
        "units": pick.tolist(),
        "values": lat[:, pick].T.tolist() if len(lat) else [],
        "sloped": sloped,
        "distance_m": x,
        "latent": tap.title,
    }


def run_huwo_report(plan: HuwoPlan, out: Path, runs: Path, command: str, limit_sps: float) -> dict:
    from .huwo_plots import plot_fig4, plot_fig5, plot_fig6, readme

    methods: dict[str, dict] = {}
    for m in plan.methods:
        run_dir = runs / f"{m}_s{plan.seed}"
        info = train(plan, m, run_dir)
        if not list_checkpoints(run_dir):
            raise RuntimeError(f"{run_dir} holds no checkpoint after training")
        curve, rewards = level_curve(run_dir), reward_curve(run_dir)
        print(f"evaluating {m}", flush=True)
        # kept in the run's evals.json per checkpoint: a report written again from the same runs reuses them
        cache, ckpt = EvalCache(run_dir), latest_checkpoint(run_dir).name
        per_terrain = {}
        for name, kind in TERRAINS.items():
            level = None if kind == "flat" else plan.level
            key = f"{ckpt}/sinusoid/{kind}/{level}/T {plan.period_s} s/{plan.eval_seconds} s/{plan.eval_worlds} worlds"
            per_terrain[name] = cache.get(key, lambda k=kind, lv=level, rd=run_dir: sinusoid(plan, rd, k, lv))
        methods[m] = info | {
            "run": str(run_dir),
            "env_steps": rewards[-1][0] if rewards else 0,
            "train_sps_median": float(np.median([r[2] for r in rewards])) if rewards else None,
            "levels": [[r["env_steps"], r["mean_level"]] for r in curve],
            "rewards": [[s, r] for s, r, _ in rewards],
            "final_mean_level": curve[-1]["mean_level"] if curve else None,
            "final_reward": float(np.mean([r for _, r, _ in rewards[-5:]])) if rewards else None,
            "terrains": per_terrain,
        }
        for name, r in per_terrain.items():
            print(
                f"  {name:9s} vx error median {r['vx_error_median']:.3f}, survival {r['survival']:.2f}",
                flush=True,
            )
    course_method = "huwo" if "huwo" in methods else next(iter(methods))
    course = neuron_course(plan, Path(methods[course_method]["run"]))
    course["method"] = course_method
    vx_med = {t: {m: methods[m]["terrains"][t]["vx_error_median"] for m in methods} for t in TERRAINS}
    summary = {
        "command": command,
        "robot": get_robot(plan.robot).name,
        "gait": train_cfg(plan).gait,
        "plan": asdict(plan) | {"methods": list(plan.methods)},
        "machine": {"processor": processor(), "limit_sps": limit_sps},
        "budget_env_steps_per_method": plan.env_steps,
        "vx_error_median": vx_med,
        "ranking": ranking(vx_med),
        "methods": {m: {k: v for k, v in d.items() if k != "terrains"} for m, d in methods.items()},
        "survival": {t: {m: methods[m]["terrains"][t]["survival"] for m in methods} for t in TERRAINS},
        "fig6": course,
    }
    out.mkdir(parents=True, exist_ok=True)
    plot_fig4(summary, out / "fig4.png")
    plot_fig5(methods, plan, out / "fig5.png")
    plot_fig6(course, out / "fig6.png")
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    (out / "README.md").write_text(readme(summary))
    print(f"wrote {out}/README.md, summary.json, fig4.png, fig5.png and fig6.png", flush=True)
    return summary


def ranking(vx_med: dict[str, dict[str, float]]) -> dict:
    """The issue's target on stairs and discrete ground: huwo's median vx error below mlp's and lstm's, and
    within 20 % of oracle's."""
    out = {}
    for t in ("stairs", "discrete"):
        m = vx_med[t]
        if not all(k in m for k in ("huwo", "mlp", "lstm", "oracle")):
            continue
        out[t] = {
            "huwo_below_mlp": m["huwo"] < m["mlp"],
            "huwo_below_lstm": m["huwo"] < m["lstm"],
            "huwo_within_20pct_of_oracle": m["huwo"] <= 1.2 * m["oracle"],
        }
        out[t]["met"] = all(out[t].values())
    return out
