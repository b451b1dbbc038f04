"""The live lab's sim side: one thread that trains or plays, and applies queued GUI changes between steps.

GUI callbacks never touch the env: they put a change on `queue`, and the sim thread applies it after the
next env step (so a change lands within one step, 20 ms of sim, or one frame while paused).
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from ..core.config import EnvCfg
from ..core.env import VelocityEnv
from ..core.gaits import GAIT_NAMES
from ..core.recorder import attach
from ..policies.checkpoints import CheckpointError, list_checkpoints
from ..policies.policy import LatentTap, Policy, load_policy, run_env_cfg
from ..policies.ppo_cfg import PPOCfg
from ..policies.train import IterationStats, Trainer
from .tsne import TsneWorker, vx_label


@dataclass
class Change:
    kind: str
    """'command', 'reset', 'checkpoint', 'save'"""
    worlds: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    label: str = ""
    value: float | str = 0.0
    reply: Callable[[object], None] | None = None
    """called from the sim thread with the applied value, or with the exception"""
    queued_at: float = field(default_factory=time.perf_counter)
    applied_at: float | None = None
    """perf_counter when the sim thread applied (or refused) it; None until then"""


class Lab:
    """Owns the env, the trainer or the policy, the frame stream and the control queue."""

    def __init__(
        self,
        runs_root: Path,
        run_dir: Path | None = None,
        train_cfg: EnvCfg | None = None,
        num_shown: int = 16,
        train_minutes: float | None = None,
        train_iterations: int | None = None,
        ppo: PPOCfg | None = None,
        record: bool = True,
    ):
        self.runs_root = Path(runs_root).resolve()
        self.runs_root.mkdir(parents=True, exist_ok=True)
        self.queue: queue.Queue[Change] = queue.Queue()
        self.paused = threading.Event()
        self.step_once = threading.Event()
        self.stop = threading.Event()
        self.speed = 1.0
        self.mode = "train" if run_dir is None else "play"
        self.trainer: Trainer | None = None
        self.policy: Policy | None = None
        self.train_stats: IterationStats | None = None
        self.train_budget = (train_minutes, train_iterations)
        self.applied: list[Change] = []
        """the last 1000 changes the sim thread took from the queue (applied or refused), oldest first"""
        self.notices: queue.Queue[tuple[str, str]] = queue.Queue()
        """(title, body) for the viewer to show in every page"""
        if run_dir is None:
            cfg = train_cfg or EnvCfg()
            self.run_dir = self.runs_root / f"lab_{cfg.robot}_{cfg.gait_label}_{cfg.action.kind}"
            self.trainer = Trainer(
                cfg, ppo or PPOCfg(), self.run_dir, quiet=True, record=record, num_shown=num_shown
            )
            self.trainer.listeners.append(self._on_iteration)
            self.env = self.trainer.env
            self.latents = self.trainer.latents
            # the PPO update runs no env steps for a few hundred ms: the sim thread applies queued
            # changes at each mini-batch's actor and critic forward and after each optimizer step too
            alg = self.trainer.runner.alg
            for net in (alg.actor, alg.critic):
                net.register_forward_pre_hook(lambda module, args: self._drain())
            alg.optimizer.register_step_post_hook(lambda opt, args, kwargs: self._drain())
        else:
            self.run_dir = Path(run_dir)
            cfg = run_env_cfg(self.run_dir)
            cfg.num_envs = max(num_shown, 1)
            self.env = VelocityEnv(cfg)
            self.policy = load_policy(self.run_dir, self.env.get_observations(), self.env.num_actions)
            self.latents = LatentTap(self.env.num_envs)
            self.latents.attach(self.policy.actor)
        if self.trainer is not None:
            self.stream, self.recorder = self.trainer.stream, self.trainer.recorder
        else:
            stamp = time.strftime("%Y%m%d-%H%M%S")
            rrd = self.runs_root / f"play_{self.run_dir.name}_{stamp}" / "session.rrd" if record else None
            self.stream, self.recorder = attach(self.env, num_shown, rrd, f"playing `{self.run_dir}`")
        self.stream.latent_source = lambda: self.latents.latest
        self.env.step_listeners.append(self._between_steps)
        self.tsne = TsneWorker(lambda emb: None)
        self._last_tsne_sample = 0.0
        self.thread = threading.Thread(target=self._run, daemon=True, name="leglab-sim")

    # -- the sim thread ----------------------------------------------------------------------------
    def start(self) -> None:
        self.thread.start()

    def _run(self) -> None:
        if self.trainer is not None:
            minutes, iters = self.train_budget
            if minutes is None and iters is None:
                iters = 10**7
            try:
                self.trainer.run(minutes=minutes, iterations=iters)
            except Exception as e:  # training must not take the server down
                self.notices.put(("training stopped", f"{type(e).__name__}: {e}"))
            if self.policy is None:  # training ended on its own: play what it learned
                self._load_policy(self.trainer.run_dir)
            self.mode = "play"
        self._play()

    def _play(self) -> None:
        # one small forward per step: a second intra-op thread spins between ops and took 44% of a core
        # (11% with one), time the page's software renderer on the same cores needs (measured, 16 worlds)
        threads = torch.get_num_threads()
        torch.set_num_threads(1)
        try:
            self._play_loop()
        finally:
            torch.set_num_threads(threads)

    def _play_loop(self) -> None:
        obs = self.env.get_observations()
        while not self.stop.is_set():
            t0 = time.perf_counter()
            with torch.inference_mode():
                actions = (
                    self.policy(obs)
                    if self.policy is not None
                    else torch.zeros(self.env.num_envs, self.env.num_actions)
                )
            obs, _, _, _ = self.env.step(actions)
            if self.policy is not None and self.policy.obs_changed:
                obs, self.policy.obs_changed = self.env.get_observations(), False
            delay = self.env.dt / max(self.speed, 1e-3) - (time.perf_counter() - t0)
            if delay > 0:
                time.sleep(delay)

    def _between_steps(self, env: VelocityEnv) -> None:
        """Runs in the sim thread after every env step: apply changes, honour pause, sample latents."""
        self._drain()
        if self.stop.is_set() and self.trainer is not None and self.mode == "train":
            self.trainer.stop_requested = True
        while self.paused.is_set() and not self.stop.is_set():
            if self.step_once.is_set():
                self.step_once.clear()
                break
            time.sleep(0.01)
            self._drain()
        now = time.perf_counter()
        latents = self.latents.latest
        if latents is not None and now - self._last_tsne_sample > 0.5:
            self._last_tsne_sample = now
            ids = np.random.default_rng().choice(env.num_envs, size=min(32, env.num_envs), replace=False)
            if env.cfg.commands.gaits:  # a gait-conditioned policy: do its latents separate the gaits?
                labels = [GAIT_NAMES[i] for i in env.command.gait_idx[ids]]
            else:
                labels = [vx_label(float(v)) for v in env.command.cmd[ids, 0]]
            self.tsne.add(latents[ids], labels)

    def _drain(self) -> None:
        while True:
            try:
                ch = self.queue.get_nowait()
            except queue.Empty:
                return
            try:
                result = self._apply(ch)
            except Exception as e:
                result = e
            ch.applied_at = time.perf_counter()
            self.applied.append(ch)
            del self.applied[:-1000]
            if ch.reply is not None:
                ch.reply(result)

    def _apply(self, ch: Change):
        env = self.env
        if ch.kind == "command":
            return env.command.apply(ch.worlds, ch.label, ch.value)
        if ch.kind == "reset":
            env.reset_now(ch.worlds)
            if self.policy is not None:
                self.policy.obs_changed = True
            return len(ch.worlds)
        if ch.kind == "save":
            if self.trainer is None:
                raise ValueError("not training: nothing to save")
            return str(self.trainer.save())
        if ch.kind == "checkpoint":
            return self._load_policy(self.checkpoint_path(str(ch.value)))
        raise ValueError(f"unknown change {ch.kind!r}")

    def _load_policy(self, path: Path) -> str:
        """Load a policy (a run folder or a checkpoint file) to play; on failure the running one stays."""
        path = Path(path)
        run_dir, ckpt = (path, None) if path.is_dir() else (path.parent, path)
        policy = load_policy(run_dir, self.env.get_observations(), self.env.num_actions, ckpt)
        self.policy = policy
        self.latents.attach(policy.actor)
        if self.trainer is not None and self.mode == "train":
            self.trainer.stop_requested = True
        self.policy.obs_changed = True
        return str(policy.checkpoint)

    # -- what the page may pick ----------------------------------------------------------------------
    def checkpoints(self) -> list[str]:
        """Checkpoint files under the runs folder, as paths relative to it."""
        out = []
        for d in sorted(p for p in self.runs_root.rglob("*") if p.is_dir()):
            out += [str(p.relative_to(self.runs_root)) for p in list_checkpoints(d)]
        return out

    def checkpoint_path(self, rel: str) -> Path:
        """Resolve a page's choice; only files under the runs folder are allowed."""
        p = (self.runs_root / rel).resolve()
        if not p.is_relative_to(self.runs_root) or not p.is_file():
            raise CheckpointError(f"{rel!r} is not a checkpoint under {self.runs_root}")
        return p

    def _on_iteration(self, stats: IterationStats) -> None:
        self.train_stats = stats
        self.stream.iteration = stats.iteration

    def close(self) -> None:
        """Finish the recording (after shutdown)."""
        if self.recorder is not None:
            self.recorder.close()

    def shutdown(self) -> None:
        self.stop.set()
        self.paused.clear()
        if self.trainer is not None:
            self.trainer.stop_requested = True
        if self.thread.is_alive():
            self.thread.join(timeout=10)
