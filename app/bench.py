"""`leglab bench`: throughput measured in one run, as ratios against the physics-only limit."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import mujoco.batch
import numpy as np
import torch

from ..core.config import EnvCfg
from ..core.env import VelocityEnv
from ..policies.ppo_cfg import PPOCfg
from ..policies.train import Trainer
from ..robots import get_robot


def _timed(fn, seconds: float) -> tuple[int, float]:
    fn()  # warm up
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        fn()
        n += 1
    return n, time.perf_counter() - t0


def limit_sps(robot: str, num_envs: int, decimation: int, seconds: float) -> float:
    """Batch stepping of the same model on all cores at the same decimation, nothing else."""
    cfg = get_robot(robot)
    model = cfg.load_model()
    b = mujoco.batch.Batch(model, num_envs, nthread=0)
    b.reset(keyframe=0)
    b.bind("ctrl")[:] = np.array(cfg.default_pose)
    n, dt = _timed(lambda: b.step(nstep=decimation), seconds)
    return n * num_envs / dt


def env_sps(cfg: EnvCfg, seconds: float) -> float:
    env = VelocityEnv(cfg)
    gen = torch.Generator().manual_seed(0)
    actions = [torch.randn(env.num_envs, env.num_actions, generator=gen) for _ in range(8)]
    i = iter(range(10**12))
    n, dt = _timed(lambda: env.step(actions[next(i) % 8]), seconds)
    return n * env.num_envs / dt


def train_sps(cfg: EnvCfg, iterations: int, listener=None) -> float:
    """Env steps per second of rsl_rl's collection + update, over `iterations` after one warm-up."""
    with tempfile.TemporaryDirectory() as d:
        trainer = Trainer(cfg, PPOCfg(), Path(d), quiet=True)
        if listener is not None:
            listener(trainer)
        trainer.run(iterations=1)
        t0 = time.perf_counter()
        trainer.run(iterations=iterations)
        dt = time.perf_counter() - t0
        return iterations * trainer.ppo.num_steps_per_env * cfg.num_envs / dt


def run_bench(robot: str = "quadruped", num_envs: int = 512, seconds: float = 5.0, iterations: int = 6) -> dict:
    if num_envs <= 0:
        raise ValueError(f"--num-envs must be positive, got {num_envs}")
    cfg = EnvCfg(robot=robot, num_envs=num_envs)
    cfg.validate()
    lim = limit_sps(robot, num_envs, cfg.decimation, seconds)
    env = env_sps(cfg, seconds)
    train = train_sps(cfg, iterations)
    return {"limit_sps": lim, "env_sps": env, "train_sps": train, "num_envs": num_envs,
            "env_ratio": env / lim, "train_ratio": train / lim}
