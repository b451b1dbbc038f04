"""`leglab report bennett`: seed 003's overconstrained quadruped trained with the instructed trot, its 0.5 m/s
target on flat ground, its top speed on rough ground beside the seed's 1.23 m/s, and velocity and torque per
joint over a run in the form of the seed's Fig. 14 (reports/bennett/)."""

from __future__ import annotations

import json
import platform
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ...core.config import EnvCfg  # noqa: E402
from ...policies.checkpoints import latest_checkpoint  # noqa: E402
from ...policies.evaluate import EvalCommand, evaluate, fixed_command_env  # noqa: E402

SEED_TOP_SPEED = 1.23
"""seed 003's highest forward speed on rough ground [m/s]"""
TARGET = {"vx": 0.5, "vx_error": 0.15, "survival": 0.95}
"""the issue's flat-ground target"""
ROUGH = (("rough", None), ("rough", 3))
"""rough ground: the 2 cm preset, and the rough type at level 3 (4.7 cm)"""


@dataclass
class BennettPlan:
    env_steps: int
    num_envs: int
    seed: int
    speeds: tuple[float, ...]
    """forward commands swept on rough ground [m/s]"""
    eval_s: float
    eval_envs: int
    trace_s: float

    @staticmethod
    def make(quick: bool, env_steps: int | None, num_envs: int | None, seed: int) -> BennettPlan:
        if quick:
            return BennettPlan(env_steps or 2 * 8 * 16 * 24, num_envs or 16, seed, (0.5, 1.0), 2.0, 4, 2.0)
        return BennettPlan(
            env_steps or 20_000_000, num_envs or 512, seed, (0.25, 0.5, 0.75, 1.0), 10.0, 32, 8.0
        )


def run_bennett_report(plan: BennettPlan, out: Path, runs: Path, command: str, limit_sps: float) -> dict:
    from ...policies.ppo_cfg import PPOCfg
    from ...policies.train import Trainer

    out.mkdir(parents=True, exist_ok=True)
    run = runs / f"bennett_trot_s{plan.seed}"
    cfg = EnvCfg(robot="bennett", gait="trot", num_envs=plan.num_envs, seed=plan.seed)
    t0 = time.time()
    trainer = Trainer(cfg, PPOCfg(), run, resume=True)
    if trainer.holds(plan.env_steps):
        done = trainer.steps_done(trainer.runner.current_learning_iteration)
        print(f"reusing {run} ({done:,} env steps)", flush=True)
    else:
        print(f"training bennett trot to {plan.env_steps:,} env steps → {run}", flush=True)
        trainer.run(env_steps=plan.env_steps)
    train_s = time.time() - t0
    ckpt = latest_checkpoint(run)

    print("evaluating on flat ground at 0.5 m/s", flush=True)
    flat = evaluate(run, EvalCommand(vx=TARGET["vx"]), plan.eval_s, plan.eval_envs)
    sweep = []
    for terrain, level in ROUGH:
        for v in plan.speeds:
            r = evaluate(run, EvalCommand(vx=v, terrain=terrain, level=level), plan.eval_s, plan.eval_envs)
            sweep.append({"terrain": terrain, "level": level, "vx_cmd": v} | _keys(r))
            print(
                f"  {terrain} level {level} vx {v}: vx_mean {r['vx_mean']:.3f}, survival {r['survival']:.2f}"
            )
    standing = [s for s in sweep if s["survival"] >= 0.9]
    top = max(standing, key=lambda s: s["vx_mean"]) if standing else None
    trace = _trace(run, top["vx_cmd"] if top else TARGET["vx"], plan.trace_s)
    _fig14(trace, out / "fig14.png")
    summary = {
        "command": command,
        "run": str(run),
        "checkpoint": str(ckpt),
        "env_steps": int(plan.env_steps),
        "num_envs": plan.num_envs,
        "seed": plan.seed,
        "train_wall_s": round(train_s, 1),
        "limit_sps": round(limit_sps),
        "machine": f"{platform.processor() or platform.machine()}, {_cpus()} cores",
        "target": TARGET,
        "flat": _keys(flat),
        "flat_target_met": bool(
            flat["vx_error"] <= TARGET["vx_error"] and flat["survival"] >= TARGET["survival"]
        ),
        "rough_sweep": sweep,
        "top_speed_rough": None
        if top is None
        else {k: top[k] for k in ("terrain", "level", "vx_cmd", "vx_mean")},
        "seed_003_top_speed": SEED_TOP_SPEED,
        "plan": asdict(plan),
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    (out / "README.md").write_text(_readme(summary))
    print(f"wrote {out}/README.md, summary.json, fig14.png")
    return summary


def _keys(r: dict) -> dict:
    return {k: r[k] for k in ("vx_error", "vx_mean", "survival", "contact_match", "unstable_resets")}


def _cpus() -> int:
    import os

    return len(os.sched_getaffinity(0))


def _trace(run: Path, vx: float, seconds: float) -> dict:
    """One world's body velocity and joint torques under a forward command on the 2 cm rough ground."""
    env, policy, obs = fixed_command_env(run, EvalCommand(vx=vx, terrain="rough"), 1, seconds)
    t, vel, tau = [], [], []
    for k in range(int(seconds / env.dt)):
        obs, _, done, _ = env.step(policy(obs))
        policy.reset(done)
        t.append(k * env.dt)
        vel.append(env.base_lin_vel[0].copy())
        tau.append(env.torques[0].copy())
    return {
        "t": np.array(t),
        "vel": np.array(vel),
        "tau": np.array(tau),
        "joints": env.robot.joint_short_names(),
        "legs": env.robot.legs,
        "leg_of_joint": env.robot.leg_of_joint,
        "vx_cmd": vx,
    }


def _fig14(tr: dict, path: Path) -> None:
    """Seed 003's Fig. 14 in form: (a) body velocity along x, y, z; (b) torque per motor, one panel per leg."""
    fig = plt.figure(figsize=(12, 8))
    grid = fig.add_gridspec(3, 4)
    for i, axis in enumerate("xyz"):
        ax = fig.add_subplot(grid[0, i] if i < 3 else grid[0, 3])
        ax.plot(tr["t"], tr["vel"][:, i], lw=1)
        if axis == "x":
            ax.axhline(tr["vx_cmd"], color="k", ls="--", lw=0.8, label="command")
            ax.axhline(SEED_TOP_SPEED, color="r", ls=":", lw=0.8, label="seed 003 top")
            ax.legend(fontsize=7)
        ax.set_title(f"(a) velocity {axis} [m/s]", fontsize=9)
        ax.set_xlabel("time [s]", fontsize=8)
    fig.add_subplot(grid[0, 3]).axis("off")
    for k, leg in enumerate(tr["legs"]):
        ax = fig.add_subplot(grid[1 + k // 2, 2 * (k % 2) : 2 * (k % 2) + 2])
        for j in [j for j, owner in enumerate(tr["leg_of_joint"]) if owner == k]:
            ax.plot(tr["t"], tr["tau"][:, j], lw=0.8, label=tr["joints"][j])
        ax.set_title(f"(b) {leg} torques [N·m]", fontsize=9)
        ax.legend(fontsize=7, loc="upper right")
        ax.set_xlabel("time [s]", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _readme(s: dict) -> str:
    f, top = s["flat"], s["top_speed_rough"]

    def ground(r: dict) -> str:
        return f"{r['terrain']} " + ("preset (2 cm)" if r["level"] is None else f"level {r['level']}")

    rows = "\n".join(
        f"| {ground(r)} | {r['vx_cmd']:.2f} | {r['vx_mean']:.3f} | {r['vx_error']:.3f} | {r['survival']:.2f} |"
        for r in s["rough_sweep"]
    )
    met = "met" if s["flat_target_met"] else "**not met**"
    top_line = (
        f"{top['vx_mean']:.2f} m/s (commanded {top['vx_cmd']:.2f}, {top['terrain']}"
        f"{'' if top['level'] is None else ' level ' + str(top['level'])}), beside seed 003's {SEED_TOP_SPEED} m/s"
        if top
        else "no command kept survival at 0.9 or above"
    )
    return f"""# Bennett quadruped report

Written by `{s["command"]}` ({s["machine"]}; the Bennett model's own physics limit {s["limit_sps"]:,} env
steps/s), from `{Path(s["checkpoint"]).name}` after {s["env_steps"]:,} env steps ({s["num_envs"]} worlds, seed
{s["seed"]}; training in this command took {s["train_wall_s"]:.0f} s: a run it finds is reused, see NOTES.md).

## Flat ground at 0.5 m/s (target: vx error ≤ 0.15, survival ≥ 0.95): {met}

vx error {f["vx_error"]:.3f}, vx {f["vx_mean"]:.3f} m/s, survival {f["survival"]:.2f}, contact match
{f["contact_match"]:.2f}.

## Top speed on rough ground: {top_line}

The policy trained on flat ground with forward commands up to 1.0 m/s, the end of leglab's command table
(`core/commands.py`; a larger command is clamped to it), so the sweep stops there. Top speed is the highest
mean forward speed at a command whose survival stayed at 0.9 or above.

| ground | vx command | vx mean | vx error | survival |
|---|---|---|---|---|
{rows}

## Velocity and torque per joint (`fig14.png`, in the form of seed 003's Fig. 14)

One world on the 2 cm rough ground at the top speed's command: (a) the body velocity along x, y and z;
(b) the torques of the hip and the two coaxial motors on each leg.
"""
