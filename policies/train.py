"""Training with rsl_rl's OnPolicyRunner: budgets in minutes or iterations, progress, checkpoints, resume."""

from __future__ import annotations

import json
import os
import statistics
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import torch
from rsl_rl.runners import DistillationRunner, OnPolicyRunner

from ..core.config import EnvCfg
from ..core.env import VelocityEnv
from .checkpoints import latest_checkpoint, list_checkpoints, load_checkpoint, load_run_config, save_atomic
from .cpu import deferred_values, foreach_adam, gather_once, rollout_threads, single_group_latents
from .methods import Curriculum, CurriculumCfg, configure, curriculum_for
from .policy import LatentTap
from .ppo_cfg import PPOCfg
from .quiet import NullWriter, reason, silenced, warn


class _BudgetReached(Exception):
    pass


class LeglabRunner(OnPolicyRunner):
    """OnPolicyRunner with atomic checkpoint writes and weights-only loading.

    A checkpoint that cannot be written (a full disk) is reported and training goes on: the last good
    checkpoint stays as it was, and `last_saved` names it.
    """

    last_saved: Path | None = None
    save_error: OSError | None = None

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        foreach_adam(self.alg)
        gather_once(self.alg)
        single_group_latents(self.alg)
        deferred_values(self.alg)

    def save(self, path: str, infos: dict | None = None) -> None:
        d = self.alg.save()
        d["iter"] = self.current_learning_iteration
        d["infos"] = infos
        levels = getattr(self.env, "levels", None)
        if levels is not None:  # a resumed curriculum run goes on from the levels it had
            d["terrain_levels"] = levels.state()
        try:
            save_atomic(d, Path(path))
        except OSError as e:
            self.save_error = e
            last = self.last_saved.name if self.last_saved else "none"
            warn(f"checkpoint {Path(path).name} not written ({reason(e)}); the last good one is {last}")
            return
        self.save_error = None
        self.last_saved = Path(path)

    def load(self, path: str, load_cfg: dict | None = None, strict: bool = True, map_location=None) -> dict:
        d = load_checkpoint(Path(path))
        if self.alg.load(d, load_cfg, strict):
            self.current_learning_iteration = d["iter"]
        levels = getattr(self.env, "levels", None)
        if levels is not None and "terrain_levels" in d:
            levels.load_state(d["terrain_levels"])
            self.env.reset_now(np.arange(self.env.num_envs))  # every world onto its tile
        return d.get("infos")


class LeglabDistillationRunner(LeglabRunner, DistillationRunner):
    """rsl_rl's distillation loop (which refuses to start without a teacher) with LeglabRunner's saving."""


@dataclass
class IterationStats:
    iteration: int
    mean_reward: float
    mean_episode_length: float
    steps_per_s: float
    elapsed_s: float
    total_steps: int
    fraction_done: float
    extras: dict = field(default_factory=dict)
    stage: int = 0
    """the curriculum stage (1, 2, …), or 0 without a curriculum"""
    collect_s: float = 0.0
    """wall time of this iteration's rollout (policy + env steps) [s]"""
    learn_s: float = 0.0
    """wall time of this iteration's PPO update (returns + epochs) [s]"""
    mean_level: float | None = None
    """the terrain curriculum's mean level after this iteration (a curriculum grid only)"""

    def as_status(self) -> dict[str, float]:
        """The numbers a frame carries as its training status (and a recording keeps)."""
        return {
            "iteration": float(self.iteration),
            "steps_per_s": self.steps_per_s,
            "mean_reward": self.mean_reward,
            "mean_episode_length": self.mean_episode_length,
            "fraction_done": self.fraction_done,
            "stage": float(self.stage),
        } | ({} if self.mean_level is None else {"mean_level": self.mean_level})


class Trainer:
    """Owns the env and the runner; `run()` trains until the budget is spent, then saves.

    It knows nothing of frame streams or recordings: whoever shows or records a session subscribes to the
    env's step listeners and to `listeners` (called after every iteration with its stats)."""

    def __init__(
        self,
        env_cfg: EnvCfg,
        ppo: PPOCfg,
        run_dir: Path,
        resume: bool = False,
        quiet: bool = False,
        method: str = "inl",
        curriculum: CurriculumCfg | None = None,
        teacher: Path | None = None,
    ):
        """`teacher`: a PPO run whose actor is distilled into a student of `ppo.policy` (policies.distill)."""
        resuming = resume and bool(list_checkpoints(Path(run_dir)))
        if resuming and (Path(run_dir) / "config.json").is_file():
            ppo = ppo.resumed_as(load_run_config(Path(run_dir))["ppo"])
        self.env_cfg, self.ppo, self.run_dir = configure(method, env_cfg), ppo, Path(run_dir)
        self.method = method
        self.run_dir.mkdir(parents=True, exist_ok=True)
        torch.manual_seed(env_cfg.seed)
        self.env = VelocityEnv(env_cfg)
        if ppo.gait_experts:
            gait = self.env.actor_obs.slice("gait")
            ppo = self.ppo = replace(ppo, gait_slice=[gait.start, gait.stop])
        runner_cls, train_cfg = LeglabRunner, ppo.to_rsl_rl()
        if teacher is not None:
            from .distill import distillation_cfg, teacher_run

            _, teacher_ppo, teacher_ckpt = teacher_run(teacher)
            runner_cls, train_cfg = LeglabDistillationRunner, distillation_cfg(ppo, teacher_ppo)
        with silenced():
            self.runner = runner_cls(self.env, train_cfg, log_dir=str(self.run_dir), device="cpu")
        if teacher is not None:
            try:
                self.runner.alg.load(teacher_ckpt, {"teacher": True}, strict=True)
            except RuntimeError as e:
                from .checkpoints import CheckpointError

                raise CheckpointError(
                    f"the teacher {teacher} does not fit this task's observation (train the student with the "
                    f"teacher's --terrain, --dr and height scan): {str(e).splitlines()[0]}"
                ) from e
        self.quiet = quiet
        # rsl_rl stores a git diff of the repository holding rsl_rl itself; for us that is the venv's, noise
        self.runner.logger.git_status_repos = []
        self.listeners: list[Callable[[IterationStats], None]] = []
        self.resumed_from: Path | None = None
        if resuming:
            self.resumed_from = latest_checkpoint(self.run_dir)
            self.runner.load(str(self.resumed_from))
            self.runner.current_learning_iteration += 1
            self.runner.last_saved = self.resumed_from
        self.curriculum = None
        curriculum = curriculum or curriculum_for(method)
        if curriculum is not None:
            self.curriculum = Curriculum(curriculum, self.env, self.runner.alg)
        config = {"env": env_cfg.to_dict(), "ppo": ppo.to_dict(), "method": method}
        if teacher is not None:
            config["teacher"] = str(teacher)
        if self.curriculum is not None:
            config["curriculum"] = asdict(self.curriculum.cfg)
            config["curriculum"]["boundaries"] = self.curriculum.cfg.boundaries()
        self.config_text = json.dumps(config, indent=2, default=str)
        (self.run_dir / "config.json").write_text(self.config_text)
        if self.curriculum is not None:  # after config.json, which keeps the task's own ranges
            self.curriculum.update(self.steps_done(self.runner.current_learning_iteration))
        self._stage_changes(self.steps_done(self.runner.current_learning_iteration))
        self.latents = LatentTap(self.env.num_envs)
        self.latents.attach(self.runner.alg.actor)
        self._progress_warned = False
        self.listeners.append(self._write_progress)
        if self.env.levels is not None:
            self.listeners.append(self._write_levels)
        self._hook_logger()

    def _stage_changes(self, steps: int) -> bool:
        """A gait-conditioned run draws gaits and commands only at resets until `changes_from_steps`, and keeps
        each episode's gait until `gait_changes_from_steps` where that is later; True when either starts now."""
        c, cmd = self.env.cfg.commands, self.env.command
        on = not c.gaits or steps >= c.changes_from_steps
        gaits_on = on and (c.gait_changes_from_steps is None or steps >= c.gait_changes_from_steps)
        started = (on and not cmd.within_episodes) or (gaits_on and not cmd.gait_changes)
        cmd.within_episodes, cmd.gait_changes = on, gaits_on
        return started

    def holds(self, env_steps: int) -> bool:
        """Whether the resumed run already holds `env_steps` env steps (a report then reuses it as it is)."""
        done = self.steps_done(self.runner.current_learning_iteration)
        return self.resumed_from is not None and done >= env_steps

    def steps_done(self, iterations: int) -> int:
        """Env steps after `iterations` completed iterations (resume-safe: counted from iteration numbers)."""
        return iterations * self.ppo.num_steps_per_env * self.env.num_envs

    def _write_progress(self, s: IterationStats) -> None:
        """One row per iteration in progress.csv: what learning curves are drawn from."""
        try:
            self._append_progress(s)
        except OSError as e:
            if not self._progress_warned:
                self._progress_warned = True
                warn(f"progress.csv not written from iteration {s.iteration} on ({reason(e)})")

    def _write_levels(self, s: IterationStats) -> None:
        """One JSON line per iteration in levels.jsonl: the terrain curriculum's levels and what moved them."""
        lv = self.env.levels
        ev = lv.take_events()
        row = {
            "iteration": s.iteration,
            "env_steps": self.steps_done(s.iteration + 1),
            "mean_level": lv.mean_level(),
            "mean_level_by_type": lv.mean_level_by_type(),
            "histogram": lv.histogram(),
            "events": asdict(ev),
            "terrain_faults_total": self.env.ground.faults_total,
            "off_map_total": self.env.ground.off_map,
        }
        try:
            with (self.run_dir / "levels.jsonl").open("a") as f:
                f.write(json.dumps(row) + "\n")
        except OSError as e:
            if not self._progress_warned:
                self._progress_warned = True
                warn(f"levels.jsonl not written from iteration {s.iteration} on ({reason(e)})")

    def _append_progress(self, s: IterationStats) -> None:
        path = self.run_dir / "progress.csv"
        new = not path.exists()
        losses = s.extras.get("loss_dict", {})
        with path.open("a") as f:
            if new:
                f.write("iteration,env_steps,mean_reward,mean_episode_length,steps_per_s,stage,bc_loss\n")
            stage = self.curriculum.stage + 1 if self.curriculum is not None else 0
            bc = losses.get("symmetry", float("nan")) if stage == 1 else float("nan")
            f.write(
                f"{s.iteration},{self.steps_done(s.iteration + 1)},{s.mean_reward:.6g},"
                f"{s.mean_episode_length:.6g},{s.steps_per_s:.1f},{stage},{bc:.6g}\n"
            )

    def _hook_logger(self) -> None:
        """Replace rsl_rl's per-iteration printout with a progress line and our listeners."""
        logger = self.runner.logger
        original = logger.log

        def log(it, start_it, total_it, collect_time, learn_time, **kw):
            args = dict(it=it, start_it=start_it, total_it=total_it, collect_time=collect_time)
            try:
                original(learn_time=learn_time, **args, **kw)
            except OSError as e:  # tensorboard on a full disk: training goes on without it
                warn(f"tensorboard logging stopped ({reason(e)}); training goes on")
                # not None: rsl_rl only saves checkpoints while it has a writer
                logger.writer = NullWriter()
                original(learn_time=learn_time, **args, **kw)
            self._after_iteration(it, collect_time, learn_time, logger, kw.get("loss_dict") or {})

        logger.log = log

    def _after_iteration(self, it: int, collect_s: float, learn_s: float, logger, loss_dict: dict) -> None:
        n = self.ppo.num_steps_per_env * self.env.num_envs
        iter_time = collect_s + learn_s
        self.total_steps += n
        elapsed = time.perf_counter() - self.t0
        done_it = it - self.start_it + 1
        # this call's progress times the wall clock; the run's (below) anneals the noise
        call_frac = (
            min(elapsed / self.budget_s, 1.0) if self.budget_s is not None else done_it / self.budget_it
        )
        frac = call_frac
        if self.budget_steps is not None:  # None under a --minutes budget
            # a budget in env steps is the run's own: an interrupted run resumed to it anneals on from where
            # it stopped, not from the start of this call (which lifted the noise cap again)
            frac = min(self.steps_done(it + 1) / self.budget_steps, 1.0)
        dist = self.runner.alg.actor.distribution
        if dist is not None and hasattr(dist, "std_range"):
            dist.std_range[1] = self.ppo.max_std(frac)
        rew = statistics.mean(logger.rewbuffer) if logger.rewbuffer else float("nan")
        length = statistics.mean(logger.lenbuffer) if logger.lenbuffer else float("nan")
        stats = IterationStats(it, rew, length, n / max(iter_time, 1e-9), elapsed, self.total_steps, frac)
        stats.extras["loss_dict"] = loss_dict
        stats.collect_s, stats.learn_s = collect_s, learn_s
        if self.env.levels is not None:
            stats.mean_level = self.env.levels.mean_level()
        stats.stage = self.curriculum.stage + 1 if self.curriculum is not None else 0
        self.last_stats = stats
        for f in self.listeners:
            f(stats)
        if self._stage_changes(self.steps_done(it + 1)) and not self.quiet:
            what = "gaits and commands" if self.env.command.gait_changes else "commands (gaits from later)"
            print(f"\n{what} now change within episodes too", flush=True)
        if self.curriculum is not None and self.curriculum.update(self.steps_done(it + 1)) and not self.quiet:
            print(f"\ncurriculum: stage {self.curriculum.cfg.stages[self.curriculum.stage].name}", flush=True)
        if not self.quiet:
            left = (elapsed / max(call_frac, 1e-9)) - elapsed
            line = (
                f"it {it:5d} | reward {rew:7.2f} | ep len {length:6.1f} | {stats.steps_per_s / 1e3:5.1f}k steps/s"
                f" | {int(left // 60)}:{int(left % 60):02d} left | {100 * frac:3.0f}%"
            )
            if stats.mean_level is not None:
                line += f" | terrain level {stats.mean_level:.2f}"
            end = "\r" if sys.stdout.isatty() else "\n"
            if sys.stdout.isatty() or it % 10 == 0 or frac >= 1.0:
                print(line, end=end, flush=True)
        if frac >= 1.0 or self.stop_requested:
            raise _BudgetReached

    def run(
        self, minutes: float | None = None, iterations: int | None = None, env_steps: int | None = None
    ) -> Path:
        """Train for `minutes` of wall clock, `iterations` more iterations, or until the run holds `env_steps`
        env steps in all (counted from iteration numbers, so a resumed run counts what it had): it stops at
        the first iteration boundary at or past them."""
        if env_steps is not None:
            if env_steps <= 0:
                raise ValueError(f"the training budget in env steps must be positive, got {env_steps}")
            if self.holds(env_steps):  # nothing to train, nothing to save
                return self.resumed_from
            per_it = self.ppo.num_steps_per_env * self.env.num_envs
            left = -(-(env_steps - self.steps_done(self.runner.current_learning_iteration)) // per_it)
            iterations = left
        if minutes is not None and minutes <= 0:
            raise ValueError(f"the training budget in minutes must be positive, got {minutes}")
        if iterations is not None and iterations <= 0:
            raise ValueError(f"the training budget in iterations must be positive, got {iterations}")
        self.budget_s = minutes * 60 if minutes is not None else None
        self.budget_steps = env_steps if minutes is None else None
        self.budget_it = iterations if iterations is not None else 10**9
        self.start_it = self.runner.current_learning_iteration
        self.total_steps = 0
        self.stop_requested = False
        self.t0 = time.perf_counter()
        try:
            with rollout_threads(self.runner.alg):
                self.runner.learn(
                    10**9 if self.budget_s is not None else self.budget_it,
                    init_at_random_ep_len=self.resumed_from is None,
                )
        except _BudgetReached:
            pass
        if not self.quiet:
            print()
        ckpt = self.save()
        try:
            self.export_onnx(ckpt)
        except OSError as e:
            warn(f"policy.onnx not written ({reason(e)}); `leglab export {self.run_dir}` writes it later")
        return ckpt

    def save(self) -> Path:
        """Write a checkpoint now; an OSError names the last good one when it cannot be written."""
        path = self.run_dir / f"model_{self.runner.current_learning_iteration}.pt"
        self.runner.save(str(path))
        if self.runner.save_error is not None:
            last = self.runner.last_saved
            raise OSError(
                f"checkpoint {path} could not be written ({reason(self.runner.save_error)});"
                f" the last good checkpoint is {last or 'none'}: free some space and continue with --resume"
            )
        if self.runner.logger.writer is not None:
            try:
                self.runner.logger.writer.flush()
            except OSError as e:
                warn(f"tensorboard events not flushed ({reason(e)})")
        return path

    def export_onnx(self, checkpoint: Path | None = None) -> Path:
        """Write RUN/policy.onnx with its deploy contract (deploy/SCHEMA.md); every finished run() does."""
        from ..deploy.export import export_onnx

        name = checkpoint.name if checkpoint else f"model_{self.runner.current_learning_iteration}.pt"
        it = self.runner.current_learning_iteration
        return export_onnx(
            self.runner.alg.actor,
            self.env,
            self.run_dir / "policy.onnx",
            self.method,
            name,
            it,
            self.ppo.policy,
        )


def default_run_dir(robot: str, gait: str, action: str) -> Path:
    root = Path(os.environ.get("LEGLAB_RUNS", "runs"))
    return root / f"{robot}_{gait}_{action}"
