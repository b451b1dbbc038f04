"""Evaluate a trained policy on fresh worlds under one fixed command."""

from __future__ import annotations

from dataclasses import asdict, field, make_dataclass
from pathlib import Path

import numpy as np
from tensordict import TensorDict

from ..core import gaits
from ..core.commands import COMMANDS
from ..core.config import RewardCfg
from ..core.env import VelocityEnv
from ..core.rewards import build_terms
from ..robots import get_robot
from .checkpoints import latest_checkpoint, load_run_config
from .policy import Policy, load_policy, run_env_cfg
from .ppo_cfg import PPOCfg

EvalCommand = make_dataclass(
    "EvalCommand",
    [(f.name, float, field(default=f.default)) for f in COMMANDS]
    + [
        ("gait", str | None, field(default=None)),
        ("terrain", str | None, field(default=None)),
        ("level", int | None, field(default=None)),
        ("dr", bool, field(default=False)),
    ],
)
EvalCommand.__module__ = __name__
EvalCommand.__doc__ = (
    "The one command every evaluated world is held at: the fields of core.commands.COMMANDS "
    f"({', '.join(f'{f.name} [{f.unit}]' for f in COMMANDS)}), plus the gait (None keeps the run's) and "
    "the terrain (None keeps the run's), its level (0-9, a terrain type's) and whether domain randomization "
    "is on (off unless asked, also for a run trained with it)."
)


def fixed_command_env(
    run_dir: Path,
    command: EvalCommand,
    num_envs: int,
    seconds: float,
    seed: int = 12345,
    checkpoint: Path | None = None,
    gait_change_phase: float | None = None,
) -> tuple[VelocityEnv, Policy, TensorDict]:
    """Fresh worlds of a run's task, all held at one command, its latest policy, and the first observations.
    `gait_change_phase` starts gait changes at that phase of the gait (`ActionCfg.gait_change_phase`) instead
    of as the run trained."""
    if seconds <= 0:
        raise ValueError(f"the evaluation length must be positive [s], got {seconds}")
    if gait_change_phase is not None and not 0.0 <= gait_change_phase < 1.0:
        raise ValueError(f"--gait-change-phase must be in [0, 1) [cycles], got {gait_change_phase}")
    latest_checkpoint(run_dir)  # fail early, with a clear message, when there is none
    cfg = run_env_cfg(run_dir)
    if gait_change_phase is not None:
        cfg.action.gait_change_phase = gait_change_phase
    cfg.num_envs, cfg.seed = num_envs, seed
    cfg.episode_s = seconds + 1.0
    if command.gait is not None:
        cfg.gait = command.gait
    if command.terrain is not None:
        cfg.terrain, cfg.terrain_level = command.terrain, command.level
    elif command.level is not None:
        raise ValueError("--level needs --terrain TYPE")
    # on only when asked: a run trained with DR is judged on the plain task unless the command says --dr
    if (
        cfg.dr.enabled
        and not command.dr
        and PPOCfg(**load_run_config(Path(run_dir))["ppo"]).actor_reads_privileged
    ):
        raise ValueError(
            f"{run_dir}'s oracle reads domain randomization's drawn values: evaluate it with --dr"
        )
    cfg.dr.enabled = bool(command.dr)
    cfg.rewards.scale = 1.0  # a curriculum's reward strength is a training device, not part of the task
    env = VelocityEnv(cfg)
    policy = load_policy(run_dir, env.get_observations(), env.num_actions, checkpoint)
    # a gait-conditioned run draws gaits per world: hold them all at one
    env.command.hold({f.name: getattr(command, f.name) for f in COMMANDS}, command.gait or cfg.gait)
    return env, policy, env.reset_now(np.arange(num_envs))


def evaluate(
    run_dir: Path,
    command: EvalCommand,
    seconds: float = 20.0,
    num_envs: int = 64,
    warmup_s: float = 1.0,
    seed: int = 12345,
    checkpoint: Path | None = None,
    switch_every: float | None = None,
    gait_change_phase: float | None = None,
) -> dict:
    """Run the latest checkpoint (or `checkpoint`); tracking is averaged over worlds still alive, after `warmup_s`.

    `switch_every` [s] changes every world's gait that often, cycling through the gaits the run trained
    (every gait with a swing, for a one-gait run), from the commanded one on; the run lasts at least one
    change into each and back to the first. `falls_by_change` then counts each fallen world once, under the
    change it fell in ("bound → pronk"; the first gait's name alone before the first change).
    """
    cycle: list[str] = []
    if switch_every is not None:
        if not switch_every > 0:
            raise ValueError(f"--gait-switch-every must be positive [s], got {switch_every}")
        cycle = switch_cycle(run_dir, command.gait)
        seconds = max(seconds, switch_every * len(cycle) + warmup_s)
    env, policy, obs = fixed_command_env(
        run_dir, command, num_envs, seconds, seed, checkpoint, gait_change_phase
    )
    every = int(round(switch_every / env.dt)) if cycle else 0
    alive = np.ones(num_envs, bool)
    err = {"vx": [], "vy": [], "yaw": []}
    vx_all, match, reward, task_reward = [], [], [], []
    # the velocity task's own table, with no per-gait additions: comparable across methods and gaits
    task_terms = build_terms(RewardCfg(gait_weights={}), env.gait_names, env.dt)
    steps = int(round(seconds / env.dt))
    warm = int(round(warmup_s / env.dt))
    # how far each world got before it fell, and how high (on stairs: how many steps it climbed)
    grid = env.ground.grid
    start = env.sim.qpos[:, :2].copy()
    ground0 = grid.height_at(start) if grid is not None else np.zeros(num_envs)
    walked, climbed = np.zeros(num_envs), np.zeros(num_envs)
    falls_by_change: dict[str, int] = {}
    for t in range(steps):
        if every and t and t % every == 0:
            env.command.apply(np.arange(num_envs), "gait", cycle[(t // every) % len(cycle)])
        obs, rew, done, _ = env.step(policy(obs))
        policy.reset(done)
        # the env resets a fallen world before returning; its pre-reset state is in terminated
        if cycle and (fell := int((alive & env.terminated).sum())):
            k = t // every
            key = f"{cycle[(k - 1) % len(cycle)]} → {cycle[k % len(cycle)]}" if k else cycle[0]
            falls_by_change[key] = falls_by_change.get(key, 0) + fell
        alive &= ~env.terminated
        xy = env.sim.qpos[:, :2]
        walked[alive] = np.maximum(walked, np.linalg.norm(xy - start, axis=1))[alive]
        if grid is not None:
            climbed[alive] = np.maximum(climbed, grid.height_at(xy) - ground0)[alive]
        if t < warm or not alive.any():
            continue
        v, w, c = env.base_lin_vel, env.base_ang_vel, env.cmd  # body frame, as of the step just taken
        a = alive
        err["vx"].append(np.abs(v[a, 0] - c[a, 0]))
        err["vy"].append(np.abs(v[a, 1] - c[a, 1]))
        err["yaw"].append(np.abs(w[a, 2] - c[a, 2]))
        vx_all.append(v[a, 0])
        match.append(np.all(env.contacts[a] == env.desired_contacts[a], axis=1))
        reward.append(rew.numpy()[a])
        g = env.command.gait_idx[a]
        task_reward.append(sum(t(env.state)[a] * t.weights[g] for t in task_terms))

    def mean(xs):
        return float(np.mean(np.concatenate(xs))) if xs else float("nan")

    return {
        "vx_error": mean(err["vx"]),
        "vy_error": mean(err["vy"]),
        "yaw_error": mean(err["yaw"]),
        "vx_mean": mean(vx_all),
        "survival": float(alive.mean()),
        "walked_m": float(np.median(walked)),
        "climbed_m": float(np.median(climbed)),
        "contact_match": mean(match),
        "reward_per_step": mean(reward),
        "task_reward_per_step": mean(task_reward),
        "terrain": env.cfg.terrain,
        "level": env.cfg.terrain_level,
        "dr": bool(env.cfg.dr.enabled),
        "checkpoint": str(policy.checkpoint),
        "iteration": policy.iteration,
        "command": asdict(command),
        "seconds": seconds,
        "num_envs": num_envs,
        "unstable_resets": int(env.unstable_count),
        "gait_change_phase": env.cfg.action.gait_change_phase,
    } | (
        {"switch_every_s": switch_every, "switch_gaits": cycle, "falls_by_change": falls_by_change}
        if cycle
        else {}
    )


def switch_cycle(run_dir: Path, first: str | None) -> list[str]:
    """The gaits an evaluation with gait changes goes through, starting at `first` (default: the run's)."""
    cfg = run_env_cfg(run_dir)
    legs = get_robot(cfg.robot, cfg.robot_cfg).num_feet
    names = gaits.gait_names_for(legs)
    cycle = list(cfg.commands.gaits) or [g for g in names if gaits.get_gait(g, legs).duty < 1]
    first = first or cfg.gait
    if first not in names:
        raise ValueError(f"unknown gait {first!r}; valid gaits: {', '.join(names)}")
    if first in cycle:
        i = cycle.index(first)
        return cycle[i:] + cycle[:i]
    return [first, *cycle]
