"""The live lab, a frame source: one sim thread that trains or plays and applies queued page changes.

Page callbacks never touch the env: `apply` puts a change on `queue`, and the sim thread applies it after
the next env step (so a change lands within one step, 20 ms of sim, or one frame while paused), and at
each mini-batch of a PPO update. The lab is the one place a session is wired: env → frame stream →
play-out buffer (the page) and recorder (the file); policy latents → t-SNE → page and recorder.
"""

from __future__ import annotations

import queue
import threading
import time
from pathlib import Path

import numpy as np
import torch

from ...core.commands import Control, frame_values
from ...core.config import EnvCfg
from ...core.env import VelocityEnv
from ...core.frames import Embedding, Frame
from ...core.playout import PlayoutBuffer
from ...core.recording import fresh_session_path
from ...core.terrain.levels import TERRAIN_LABELS, tile_values
from ...policies.checkpoints import CheckpointError, list_checkpoints
from ...policies.policy import LatentTap, Policy, load_policy, run_env_cfg
from ...policies.ppo_cfg import PPOCfg
from ...policies.train import IterationStats, Trainer
from ...robots import get_robot
from .session import RECORD_MAX_GB, SHOWN_WORLDS, TRAIN_RECORD_HZ, follow_training, record_session
from .source import Change, Status, clamped, training_fields, training_progress
from .tsne import TSNE_LABELS, TsneWorker, tsne_labels

CHOICES_EVERY_S = 5.0
"""how often the checkpoint dropdown's choices are listed again [s]"""
DRAIN_EVERY_S = 0.02
"""during an update, the sim thread applies queued changes at most this often [s of wall clock]"""
MAX_QUEUED = 256
"""changes waiting for the sim thread at most; a page flooding it is refused beyond this"""
DRIVE_RELEASE_S = 1.5
"""a driving page repeats its stick every 0.5 s; after this long without a word its world slows to a stop
[s of wall clock] (a closed tab or a lost connection never sends the key's release)"""


def drain_in_layers(net: torch.nn.Module, drain) -> None:
    """Call `drain` as each layer of `net` runs: after its forward, and when its output's gradient is
    computed in a backward pass (on the calling thread, as CPU autograd runs)."""

    def after_forward(module, args, out) -> None:
        if torch.jit.is_tracing():  # a traced copy (an export) must never apply the page's changes mid-trace
            return
        drain()
        out = out[0] if isinstance(out, tuple) else out
        if isinstance(out, torch.Tensor) and out.requires_grad:
            out.register_hook(lambda grad: drain())

    for m in net.modules():
        if next(m.children(), None) is None and next(m.parameters(recurse=False), None) is not None:
            m.register_forward_hook(after_forward)


class Lab:
    """Owns the env, the trainer or the policy, the frame stream and the change queue."""

    def __init__(
        self,
        runs_root: Path,
        run_dir: Path | None = None,
        train_cfg: EnvCfg | None = None,
        num_shown: int = SHOWN_WORLDS,
        train_minutes: float | None = None,
        train_iterations: int | None = None,
        ppo: PPOCfg | None = None,
        record: bool = True,
        record_hz: float | None = None,
        record_max_gb: float | None = RECORD_MAX_GB,
    ):
        """`record_hz` None records a training session at TRAIN_RECORD_HZ and a play session at every step."""
        self.runs_root = Path(runs_root).resolve()
        self.runs_root.mkdir(parents=True, exist_ok=True)
        self.queue: queue.Queue[Change] = queue.Queue(maxsize=MAX_QUEUED)
        self.refused_full = 0
        """changes refused because the queue was full (a flood)"""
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
        self._notices: queue.Queue[tuple[str, str]] = queue.Queue()
        self._drained_at = 0.0
        if run_dir is None:
            cfg = train_cfg or EnvCfg()
            robot = get_robot(cfg.robot, cfg.robot_cfg).name
            ppo = ppo or PPOCfg.for_task(cfg)
            kind = "" if ppo.policy == "mlp" else f"_{ppo.policy}"
            self.run_dir = self.runs_root / f"lab_{robot}_{cfg.gait_label}_{cfg.action.kind}{kind}"
            self.trainer = Trainer(cfg, ppo, self.run_dir, quiet=True)
            self.trainer.listeners.append(self._on_iteration)
            self.env = self.trainer.env
            self.latents = self.trainer.latents
            # the update runs no env steps (a few hundred ms for an MLP, seconds for a Transformer-XL): the
            # sim thread applies queued changes as its layers run, forward and backward, and after each
            # optimizer step too
            alg = self.trainer.runner.alg
            for net in (alg.actor, alg.critic):
                drain_in_layers(net, self._drain_soon)
            for opt in (v for v in vars(alg).values() if isinstance(v, torch.optim.Optimizer)):
                opt.register_step_post_hook(lambda opt, args, kwargs: self._drain())
            rrd = fresh_session_path(self.run_dir) if record else None
            config_text = f"```json\n{self.trainer.config_text}\n```"
        else:
            self.run_dir = Path(run_dir)
            cfg = run_env_cfg(self.run_dir)
            cfg.num_envs = max(num_shown, 1)
            self.env = VelocityEnv(cfg)
            self.policy = load_policy(self.run_dir, self.env.get_observations(), self.env.num_actions)
            self.latents = LatentTap(self.env.num_envs)
            self.latents.attach(self.policy.actor)
            stamp = time.strftime("%Y%m%d-%H%M%S")
            rrd = self.runs_root / f"play_{self.run_dir.name}_{stamp}" / "session.rrd" if record else None
            config_text = f"playing `{self.run_dir}`"
        if record_hz is None and self.trainer is not None:
            record_hz = TRAIN_RECORD_HZ
        self.stream, self.recorder = record_session(
            self.env, rrd, num_shown, config_text, record_hz, record_max_gb
        )
        if self.trainer is not None:
            follow_training(self.trainer, self.stream, self.recorder)
        self.stream.latent_source = lambda: self.latents.latest
        self.env.step_listeners.append(self._between_steps)
        # every step goes to the play-out buffer, which evens out the PPO update's gap for the page
        self.buffer = PlayoutBuffer()
        self.stream.add_sink(lambda f: self.buffer.push(f, time.perf_counter()))
        self.tsne = TsneWorker(self._on_embedding)
        self.tsne.on_error = lambda e: self._notices.put(("t-SNE", str(e)))
        self.tsne_every = 0.0
        self._choices_at, self._choices_cache = -1e9, []
        self._last_tsne_sample = self._last_tsne_auto = 0.0
        self.tsne_label = "auto"
        self.level_history: list[tuple[int, float]] = []
        """(iteration, mean terrain level) of a curriculum run, for its panel"""
        self.thread = threading.Thread(target=self._run, daemon=True, name="leglab-sim")

    # -- the frame-source protocol -------------------------------------------------------------------
    @property
    def robot(self):
        return self.env.robot

    @property
    def worlds(self) -> np.ndarray:
        return self.stream.worlds

    @property
    def reward_names(self) -> list[str]:
        return [t.name for t in self.env.reward_terms]

    @property
    def terrain(self):
        """The terrain grid the worlds walk on (None on a preset ground)."""
        return self.env.grid

    def curriculum(self) -> tuple[dict[str, list[int]], list[float], list[float]] | None:
        """The level histogram per terrain type and the mean level per iteration, on a curriculum grid."""
        lv = self.env.levels
        if lv is None:
            return None
        its, means = zip(*self.level_history, strict=True) if self.level_history else ((), ())
        return lv.histogram(), list(its), list(means)

    def sample(self, dt_wall: float) -> Frame | None:
        now = time.perf_counter()
        if self.tsne_every > 0 and now - self._last_tsne_auto > self.tsne_every:
            self._last_tsne_auto = now
            self.tsne.request()
        return self.buffer.sample(dt_wall)

    def controls(self) -> list[Control]:
        play = [
            Control("Pause", "checkbox", default=self.paused.is_set(), folder="Playback"),
            Control("Step", "button", folder="Playback"),
            Control("Reset", "button", folder="Playback"),
            Control("speed", "slider", 0.1, 4.0, 0.1, self.speed, folder="Playback"),
        ]
        training = [
            Control("save checkpoint", "button", folder="Training", disabled=self.trainer is None),
            Control(
                "checkpoint",
                "dropdown",
                default="(none)",
                options=("(none)", *self.checkpoints()),
                folder="Training",
            ),
        ]
        tsne = [
            Control("refresh t-SNE", "button", folder="t-SNE"),
            Control("t-SNE every [s]", "slider", 0, 60, 5, 0, folder="t-SNE"),
            Control("t-SNE label", "dropdown", default="auto", options=TSNE_LABELS, folder="t-SNE"),
        ]
        return play + self.env.command.controls() + self.env.terrain_controls() + training + tsne

    @property
    def latent_title(self) -> str:
        """The latent plot's title: which layer or memory the units are read from."""
        return self.latents.title

    def control_values(self, frame: Frame, k: int) -> dict[str, float | str]:
        out = frame_values(frame, k) | {"commands": self.env.command.describe(int(self.worlds[k]))}
        return out | tile_values(self.env.grid, frame, k)

    def apply(self, change: Change) -> None:
        """Playback switches act at once (the sim thread polls them); the rest waits for the sim thread."""
        label = change.label
        if label == "Pause":
            self.paused.set() if change.value else self.paused.clear()
        elif label == "Step":
            self.step_once.set()
        elif label == "speed":
            self.speed = clamped(change.value, 0.1, 4.0, self.speed)
        elif label == "refresh t-SNE":
            if not self.tsne.request() and change.reply:
                change.reply(RuntimeError("an embedding is already running"))
        elif label == "t-SNE every [s]":
            self.tsne_every = clamped(change.value, 0.0, 60.0, 0.0)
        elif label == "checkpoint" and change.value == "(none)":
            return
        else:
            try:
                self.queue.put_nowait(change)
            except queue.Full:
                self.refused_full += 1
                if change.reply:
                    change.reply(RuntimeError("too many changes are waiting; this one was dropped"))

    def status(self, frame: Frame | None) -> Status:
        s = self.train_stats
        if self.mode == "play" or s is None:
            src = self.policy.checkpoint if self.policy else "training starts…"
            fields = {"mode": self.mode, "robot": self.robot.name, "policy": f"`{src}`"}
            return Status(fields | self._recording_field(), 100.0, self._choices())
        status = s.as_status()
        fields = {"mode": "training", "robot": self.robot.name} | training_fields(status)
        return Status(fields | self._recording_field(), training_progress(status), self._choices())

    def _recording_field(self) -> dict[str, str]:
        return {"recording": self.recorder.describe()} if self.recorder is not None else {}

    def embedding(self) -> Embedding | None:
        return self.tsne.last

    def notices(self) -> list[tuple[str, str]]:
        out = []
        while not self._notices.empty():
            out.append(self._notices.get())
        return out

    def _on_embedding(self, emb: Embedding) -> None:
        if self.recorder is not None:  # t-SNE snapshots go into the recording, viewer or not
            self.recorder.log_tsne(self.stream.step * self.env.dt, emb)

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
                self._notices.put(("training stopped", f"{type(e).__name__}: {e}"))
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
            obs, _, done, _ = self.env.step(actions)
            if self.policy is not None:
                self.policy.reset(done)
            if self.policy is not None and self.policy.obs_changed:
                obs, self.policy.obs_changed = self.env.get_observations(), False
            delay = self.env.dt / max(self.speed, 1e-3) - (time.perf_counter() - t0)
            if delay > 0:
                time.sleep(delay)

    def _between_steps(self, env: VelocityEnv) -> None:
        """Runs in the sim thread after every env step: apply changes, honour pause, sample latents."""
        self._drain()
        env.command.release_stale(time.perf_counter(), DRIVE_RELEASE_S)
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
            self.tsne.add(latents[ids], tsne_labels(env, ids, self.tsne_label))

    def _drain_soon(self) -> None:
        if time.perf_counter() - self._drained_at >= DRAIN_EVERY_S:
            self._drain()

    def _drain(self) -> None:
        self._drained_at = time.perf_counter()
        while True:
            try:
                ch = self.queue.get_nowait()
            except queue.Empty:
                return
            try:
                result = self._apply(ch)
            except Exception as e:
                result = e
            ch.applied_at, ch.result = time.perf_counter(), result
            self.applied.append(ch)
            del self.applied[:-1000]
            if ch.reply is not None:
                ch.reply(result)

    def _apply(self, ch: Change):
        env = self.env
        worlds = np.arange(env.num_envs) if ch.worlds is None else np.asarray(ch.worlds, np.int64)
        if ch.label == "Reset":
            env.reset_now(worlds)
            if self.policy is not None:
                self.policy.obs_changed = True
            return len(worlds)
        if ch.label == "save checkpoint":
            if self.trainer is None:
                raise ValueError("not training: nothing to save")
            saved = str(self.trainer.save())
            self._choices_at = -1e9  # the page lists it at once
            return saved
        if ch.label == "checkpoint":
            return self._load_policy(self.checkpoint_path(str(ch.value)))
        if ch.label == "t-SNE label":
            if str(ch.value) not in TSNE_LABELS:
                raise ValueError(f"unknown t-SNE label {ch.value!r}; labels: {', '.join(TSNE_LABELS)}")
            self.tsne_label = str(ch.value)
            self.tsne.samples.clear()  # points labelled the old way would mix two legends
            return self.tsne_label
        if ch.label in TERRAIN_LABELS:
            kind, level = (str(ch.value), None) if ch.label == TERRAIN_LABELS[0] else (None, float(ch.value))
            moved = env.send_to(worlds, kind, level)
            if self.policy is not None:
                self.policy.obs_changed = True
            return moved
        if ch.label == "drive":
            return env.command.drive(worlds, str(ch.value), time.perf_counter())
        return env.command.apply(worlds, ch.label, ch.value)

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
    def _choices(self) -> list[str]:
        """`checkpoints()`, listed again at most every 5 s: the panel asks at 5 Hz, a runs folder can be large."""
        now = time.perf_counter()
        if now - self._choices_at > CHOICES_EVERY_S:
            self._choices_at, self._choices_cache = now, self.checkpoints()
        return self._choices_cache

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
        self.buffer.expect_gap(stats.learn_s)  # the page plays on through the next update
        if self.env.levels is not None:
            self.level_history.append((stats.iteration, self.env.levels.mean_level()))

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
