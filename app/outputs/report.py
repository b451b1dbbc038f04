"""`leglab report gaits`: instruction vs imitation learning, the gait set, motion adaption, test terrains.

One command reproduces seed 000's comparison (INL learns faster than IML, and adapts its period and
amplitude at run time) against two IML baselines, the mimic reward (seed 000) and seed 001's BC + PPO
curriculum, then tests every policy on seed 001's four terrains. Each training run lives in its own folder
under the runs directory and is marked done when finished, so an interrupted report resumes the runs it had
not finished and never retrains a finished one. Evaluations are cached beside each run for the same reason.
"""

from __future__ import annotations

import json
import os
import shlex
import sys
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from ...core.config import EnvCfg
from ...core.terrain import TERRAINS
from ...policies.checkpoints import list_checkpoints
from ...policies.evaluate import EvalCommand, evaluate
from ...policies.methods import CurriculumCfg, curriculum_for
from ...policies.ppo_cfg import PPOCfg
from .report_plan import (
    AMPLITUDES,
    BC_CURRICULUM_STEPS,
    CONDITIONED_SCHEDULE,
    PERIODS,
    ROLLOUT,
    SWITCH_EVERY_S,
    TEST_TERRAINS,
    TRAIN_SHARE,
    ReportPlan,
    RunSpec,
    plan_runs,
    target_command,
)
from .targets import (
    TARGET_CONTACT_MATCH,
    TARGET_SURVIVAL,
    TARGET_VX_ERROR,
    compare,
    mean_steps,
    meets_gait,
    steps_to_target,
    why_not_faster,
)


def train_run(spec: RunSpec, plan: ReportPlan, run_dir: Path) -> int:
    """Train one run to the plan's iteration budget, resuming a partial one; a finished run is left alone.
    Returns the iterations trained now."""
    from ...policies.train import Trainer

    if (run_dir / "done.json").exists():
        print(f"  {spec.name}: finished earlier, kept", flush=True)
        return 0
    cfg = EnvCfg(gait=spec.gait, num_envs=plan.num_envs, seed=spec.seed)
    cfg.commands.gaits = spec.gaits
    budget = spec.iterations * ROLLOUT * plan.num_envs
    if spec.gaits:  # the changes within episodes, at the defaults' places in this run's budget
        cfg.commands.changes_from_steps, cfg.commands.gait_changes_from_steps = (
            round(f * budget) for f in CONDITIONED_SCHEDULE
        )
    ppo = PPOCfg.for_task(cfg, save_interval=plan.save_interval)  # what `leglab train` trains on this task
    curriculum = curriculum_for(spec.method, budget / BC_CURRICULUM_STEPS)
    resume = bool(list_checkpoints(run_dir)) if run_dir.exists() else False
    trainer = Trainer(cfg, ppo, run_dir, resume=resume, quiet=True, method=spec.method, curriculum=curriculum)
    left = spec.iterations - trainer.runner.current_learning_iteration
    if resume:
        print(f"  {spec.name}: resuming at iteration {trainer.runner.current_learning_iteration}", flush=True)
    t0 = time.perf_counter()
    if left > 0:
        trainer.listeners.append(lambda s: _progress(spec, s))
        trainer.run(iterations=left)
    wall = time.perf_counter() - t0
    (run_dir / "done.json").write_text(json.dumps({"iterations": spec.iterations, "wall_s": wall}))
    print(f"\r  {spec.name}: trained in {wall:.0f} s{' ' * 30}", flush=True)
    return max(left, 0)


def _progress(spec: RunSpec, s) -> None:
    if s.iteration % 10 == 0 or s.iteration + 1 >= spec.iterations:
        end = "\r" if sys.stdout.isatty() else "\n"
        print(
            f"  {spec.name}: iteration {s.iteration + 1}/{spec.iterations}, reward {s.mean_reward:.2f}",
            end=end,
        )


class EvalCache:
    """Evaluations of one run, kept in its folder (evals.json), keyed by what was evaluated."""

    def __init__(self, run_dir: Path):
        self.path = run_dir / "evals.json"
        try:
            self.data = json.loads(self.path.read_text()) if self.path.exists() else {}
        except json.JSONDecodeError:
            self.data = {}  # a run interrupted mid-write: evaluate again

    def get(self, key: str, fn) -> dict:
        if key not in self.data:
            self.data[key] = fn()
            tmp = self.path.with_suffix(".tmp")
            tmp.write_text(json.dumps(self.data))
            tmp.replace(self.path)
        return self.data[key]


def learning_curve(spec: RunSpec, plan: ReportPlan, run_dir: Path) -> list[dict]:
    """vx error under the gait's target command at every checkpoint, against env steps."""
    cache = EvalCache(run_dir)
    steps_per_it = ROLLOUT * plan.num_envs
    points = []
    for ckpt in list_checkpoints(run_dir):
        it = int(ckpt.stem.split("_")[1])
        r = cache.get(
            f"curve/{ckpt.name}",
            lambda c=ckpt: evaluate(
                run_dir, target_command(spec.gait), plan.curve_seconds, plan.curve_envs, checkpoint=c
            ),
        )
        points.append({"iteration": it, "env_steps": (it + 1) * steps_per_it, **_brief(r)})
    return points


def _brief(r: dict) -> dict:
    keys = ("vx_error", "survival", "contact_match", "reward_per_step", "task_reward_per_step")
    return {k: (None if r[k] is None or not np.isfinite(r[k]) else round(float(r[k]), 4)) for k in keys}


def read_progress(run_dir: Path) -> dict[str, np.ndarray]:
    path = run_dir / "progress.csv"
    if not path.exists():
        return {}
    rows = np.genfromtxt(path, delimiter=",", names=True)
    rows = np.atleast_1d(rows)
    # a resumed run repeats the iterations after its last checkpoint: keep the latest row of each
    _, last = np.unique(rows["iteration"][::-1], return_index=True)
    rows = rows[::-1][last]
    return {k: rows[k] for k in rows.dtype.names}


def run_report(plan: ReportPlan, out: Path, runs_root: Path, command_line: str, quick: bool) -> dict:
    from .report_plots import write_plots, write_readme

    cores = os.cpu_count() or 1
    specs = plan_runs(plan)
    todo = [s for s in specs if not (runs_root / s.name / "done.json").exists()]
    steps = sum(s.iterations for s in todo) * ROLLOUT * plan.num_envs
    print(f"report gaits: {len(specs)} runs × {plan.iterations} iterations × {plan.num_envs} worlds → {out}")
    out.mkdir(parents=True, exist_ok=True)
    runs_root.mkdir(parents=True, exist_ok=True)
    # wall times mean little without the machine's speed: its physics limit, measured now (2 × 2 s)
    from ..bench.throughput import limit_sps

    task = EnvCfg()
    lim = limit_sps("quadruped", plan.num_envs, task.decimation, 2.0, bound=task.action.bound)
    print(f"  this machine's physics limit: {lim / 1e3:.1f}k env steps/s ({plan.num_envs} worlds)")
    # a first guess; after each run, the rate the runs so far actually trained at
    minutes = steps / (TRAIN_SHARE * lim) / 60
    print(
        f"  {len(todo)} to train on {cores} CPU cores: about {minutes:.0f} min"
        f"{'' if cores >= 4 else ' (few cores: slower, but it finishes)'}; the evaluations come after"
    )
    t0 = time.perf_counter()
    trained_s, trained_steps = 0.0, 0
    for k, spec in enumerate(specs):
        print(f"[{k + 1}/{len(specs)}] {spec.name}", flush=True)
        t_run = time.perf_counter()
        if trained := train_run(spec, plan, runs_root / spec.name):
            trained_s += time.perf_counter() - t_run
            trained_steps += trained * ROLLOUT * plan.num_envs
            left = sum(s.iterations for s in specs[k + 1 :] if s in todo) * ROLLOUT * plan.num_envs
            if left > 0:
                print(f"  about {left / trained_steps * trained_s / 60:.0f} min of training left", flush=True)

    print("evaluating checkpoints (learning curves)", flush=True)
    curves = {s.name: learning_curve(s, plan, runs_root / s.name) for s in specs}
    progress = {s.name: read_progress(runs_root / s.name) for s in specs}

    per_seed: dict[str, dict[str, list]] = {}
    per_seed_gait: dict[str, dict[str, list]] = {}
    for s in specs:
        if s.gaits:
            continue
        c = curves[s.name]
        per_seed.setdefault(s.method, {}).setdefault(s.gait, []).append(steps_to_target(c))
        per_seed_gait.setdefault(s.method, {}).setdefault(s.gait, []).append(steps_to_target(c, meets_gait))
    comparison = compare(per_seed, plan.budget_of)
    comparison_gait = compare(per_seed_gait, plan.budget_of)
    gait_why = why_not_faster(
        comparison_gait, {s.method: curves[s.name] for s in specs if not s.gaits and s.gait == "trot"}
    )

    print("evaluating gaits, motion adaption and terrains", flush=True)
    policies = [s for s in specs if s.seed == 0]
    gaits, adaption, terrain, conditioned = {}, {}, {}, {}
    switch_survival, switch_falls = None, None
    for s in policies:
        run_dir = runs_root / s.name
        cache = EvalCache(run_dir)

        def ev(key: str, c: EvalCommand, rd=run_dir, cache=cache) -> dict:
            return _brief(cache.get(key, lambda: evaluate(rd, c, plan.eval_seconds, plan.eval_envs)))

        if s.gaits:
            conditioned = {g: ev(f"gait/{g}", target_command(g)) for g in plan.gaits}
            # every world changes gait every 2 s, through all of the set (issue 18's switching check)
            switching = cache.get(
                f"switch/{SWITCH_EVERY_S}",
                lambda rd=run_dir: evaluate(
                    rd, target_command("trot"), plan.eval_seconds, plan.eval_envs, switch_every=SWITCH_EVERY_S
                ),
            )
            switch_survival = switching["survival"]
            switch_falls = switching.get("falls_by_change")  # None in an evaluation cached before it
            continue
        cmd = target_command(s.gait)

        terrain[s.name] = {t: ev(f"terrain/{t}", _with(cmd, terrain=t)) for t in TEST_TERRAINS}
        if s.method != "inl":
            continue
        gaits[s.gait] = terrain[s.name]["flat"]
        table = {}
        for f in PERIODS:
            table[f"period×{f}"] = ev(f"period/{f}", _with(cmd, period_scale=f))
        for f in AMPLITUDES:
            table[f"amplitude×{f}"] = ev(f"amplitude/{f}", _with(cmd, amplitude_scale=f))
        adaption[s.gait] = table

    cur = CurriculumCfg(
        scale=plan.iterations_of("bc_curriculum") * ROLLOUT * plan.num_envs / BC_CURRICULUM_STEPS
    )
    summary = {
        "command": command_line,
        "quick": quick,
        "cores": cores,
        "limit_sps": round(lim),
        "wall_s": round(time.perf_counter() - t0, 1),
        "trained_now": len(todo),
        "train_wall_s": round(sum(_done(runs_root / sp.name).get("wall_s", 0.0) for sp in specs), 1),
        "plan": asdict(plan)
        | {"steps_per_run": plan.steps_per_run, "budget_steps": {m: plan.budget_of(m) for m in plan.methods}},
        "target": {"vx_error": TARGET_VX_ERROR, "vx": 0.5, "step_gait_vx": 0.0},
        "gait_target": {
            "vx_error": TARGET_VX_ERROR,
            "contact_match": TARGET_CONTACT_MATCH,
            "survival": TARGET_SURVIVAL,
        },
        "steps_to_target": mean_steps(per_seed),
        "steps_to_target_per_seed": per_seed,
        "inl_vs_iml": comparison,
        "steps_to_gait_target": mean_steps(per_seed_gait),
        "steps_to_gait_target_per_seed": per_seed_gait,
        "inl_vs_iml_gait": comparison_gait,
        "gait_target_why": gait_why,
        "gaits": gaits,
        "adaption": adaption,
        "gait_conditioned": conditioned,
        "switch_survival": switch_survival,
        "switch_falls": switch_falls,
        "switch_every_s": SWITCH_EVERY_S,
        "terrain": terrain,
        "terrains": {
            t: {"friction": TERRAINS[t].friction, "roughness_cm": TERRAINS[t].roughness_cm}
            for t in TEST_TERRAINS
        },
        "curriculum": {
            "seed_stage_steps": [s.steps for s in cur.stages],
            "scale": cur.scale,
            "stage_starts": cur.boundaries(),
        },
        "curves": curves,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    write_plots(summary, progress, out)
    write_readme(summary, out)
    print(f"wrote {out}/README.md, summary.json and plots in {summary['wall_s']:.0f} s")
    return summary


def _done(run_dir: Path) -> dict:
    try:
        return json.loads((run_dir / "done.json").read_text())
    except (OSError, json.JSONDecodeError):
        return {}


def _with(cmd: EvalCommand, **kw) -> EvalCommand:
    return EvalCommand(**(cmd.__dict__ | kw))


def command_line(argv: list[str]) -> str:
    return "leglab " + shlex.join(argv)
