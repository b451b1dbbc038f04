"""`leglab bench`: throughput measured in one run, as ratios against the physics-only limit."""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable
from functools import partial
from pathlib import Path

import mujoco.batch
import numpy as np
import torch

from ...core.config import EnvCfg
from ...core.env import VelocityEnv
from ...core.gaits import default_gait
from ...policies.cpu import wrapped
from ...policies.ppo_cfg import PPOCfg
from ...policies.train import Trainer
from ...robots import get_robot
from .viewer_cost import viewer_train_sps


def _timed(fn, seconds: float) -> tuple[int, float]:
    fn()  # warm up
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        fn()
        n += 1
    return n, time.perf_counter() - t0


def limit_stepper(
    robot: str, num_envs: int, decimation: int, bound: float | None = None, robot_cfg: str | None = None
) -> Callable[[], None]:
    """One env step of batch physics on the robot's model on all cores at `decimation`, nothing else.

    With `bound`, joint targets are q0 + bound·tanh(N(0, 1)), drawn ahead of time: the same target
    distribution the env bench's random actions give, so contacts cost the same in both.
    """
    cfg = get_robot(robot, robot_cfg)
    model = cfg.load_model()
    b = mujoco.batch.Batch(model, num_envs, nthread=0)
    b.reset(keyframe=0 if model.nkey else -1)
    ctrl = b.bind("ctrl")
    q0 = np.array(cfg.default_pose)
    ctrl[:] = q0
    rng = np.random.default_rng(0)
    targets = [q0 + (bound or 0.0) * np.tanh(rng.standard_normal((num_envs, len(q0)))) for _ in range(8)]
    i = iter(range(10**12))

    def step():
        if bound:
            ctrl[:] = targets[next(i) % 8]
        b.step(nstep=decimation)

    return step


def limit_sps(
    robot: str,
    num_envs: int,
    decimation: int,
    seconds: float,
    bound: float | None = None,
    robot_cfg: str | None = None,
) -> float:
    """The physics limit (`limit_stepper`) over `seconds` [env steps/s]."""
    n, dt = _timed(limit_stepper(robot, num_envs, decimation, bound, robot_cfg), seconds)
    return n * num_envs / dt


def grid_limit_sps(cfg: EnvCfg, seconds: float) -> float:
    """The physics limit on `cfg`'s ground: its batch with every world on its start tile (and, with DR on,
    its per-world model fields), stepped with random targets as `limit_sps`, nothing else."""
    env = VelocityEnv(cfg)
    b, ctrl = env.sim.batch, env.sim.ctrl
    rng = np.random.default_rng(0)
    q0 = env.q0
    targets = [
        q0 + cfg.action.bound * np.tanh(rng.standard_normal((env.num_envs, q0.size))) for _ in range(8)
    ]
    i = iter(range(10**12))
    state = env.sim.qpos.copy(), env.sim.qvel.copy()

    def step():
        k = next(i)
        if k % 100 == 0:  # back on the tiles before a world walks off them or falls over
            env.sim.qpos[:], env.sim.qvel[:] = state
        ctrl[:] = targets[k % 8]
        b.step(nstep=cfg.decimation)

    n, dt = _timed(step, seconds)
    return n * env.num_envs / dt


def terrain_bench(robot: str, num_envs: int, seconds: float, iterations: int) -> dict:
    """The default grid: its physics limit, the env step and PPO against it; then what domain
    randomization's per-world model fields cost the physics, and the whole DR env step."""
    cfg = EnvCfg(robot=robot, num_envs=num_envs, terrain="grid")
    cfg.validate()
    lim = grid_limit_sps(cfg, seconds)
    env = env_sps(cfg, seconds)
    train = train_sps(cfg, iterations)
    dr_cfg = EnvCfg(robot=robot, num_envs=num_envs, terrain="grid")
    dr_cfg.dr.enabled = True
    dr_lim = grid_limit_sps(dr_cfg, seconds)
    dr_env = env_sps(dr_cfg, seconds)
    return {
        "terrain_limit_sps": lim,
        "terrain_env_sps": env,
        "terrain_env_ratio": env / lim,
        "terrain_train_sps": train,
        "terrain_train_ratio": train / lim,
        "dr_fields_limit_sps": dr_lim,
        "dr_fields_cost": 1.0 - dr_lim / lim,
        "dr_env_sps": dr_env,
        "dr_env_ratio": dr_env / lim,
    }


def env_stepper(cfg: EnvCfg) -> Callable[[], None]:
    """One step of the whole env (observations, rewards, resets) with random actions."""
    env = VelocityEnv(cfg)
    gen = torch.Generator().manual_seed(0)
    actions = [torch.randn(env.num_envs, env.num_actions, generator=gen) for _ in range(8)]
    i = iter(range(10**12))
    return lambda: env.step(actions[next(i) % 8])


def env_sps(cfg: EnvCfg, seconds: float) -> float:
    n, dt = _timed(env_stepper(cfg), seconds)
    return n * cfg.num_envs / dt


def train_sps(
    cfg: EnvCfg,
    iterations: int,
    record: bool = False,
    parts: dict | None = None,
    ppo: PPOCfg | None = None,
    between: Callable[[float], None] | None = None,
) -> float:
    """Env steps per second of rsl_rl's collection + update, over `iterations` after one warm-up.

    With `record`, the session recorder takes every step of the 16 shown worlds, as `leglab train` does.
    `parts`, when given, receives the mean seconds per iteration of the rollout and of the update, and the
    networks' floating-point work per iteration in each (`rollout_gflop_per_it`, `update_gflop_per_it`,
    counted by torch's FlopCounterMode over the warm-up iteration: matrix products and attention). `between`
    runs after every iteration, off the clock, with that iteration's own seconds.
    """
    from ...core.recording import fresh_session_path
    from ..lab.session import SHOWN_WORLDS, follow_training, record_session

    with tempfile.TemporaryDirectory() as d:
        trainer = Trainer(cfg, ppo or PPOCfg.for_task(cfg), Path(d), quiet=True)
        recorder = None
        if record:
            stream, recorder = record_session(
                trainer.env, fresh_session_path(Path(d)), SHOWN_WORLDS, trainer.config_text
            )
            follow_training(trainer, stream, recorder)
        if parts is None:
            trainer.run(iterations=1)
        else:
            parts |= count_flops(trainer)
        times: list[tuple[float, float]] = []
        off_clock = 0.0  # seconds spent in `between`
        last = 0.0  # when the last iteration's `between` ended

        def after(s) -> None:
            nonlocal off_clock, last
            now = time.perf_counter()
            times.append((s.collect_s, s.learn_s))
            if between is not None:
                between(now - last)
            last = time.perf_counter()
            off_clock += last - now

        trainer.listeners.append(after)
        t0 = last = time.perf_counter()
        trainer.run(iterations=iterations)
        dt = time.perf_counter() - t0 - off_clock
        if parts is not None and times:
            parts["collect_s_per_it"] = float(np.mean([c for c, _ in times]))
            parts["update_s_per_it"] = float(np.mean([u for _, u in times]))
        if recorder is not None:
            recorder.close()
        return iterations * trainer.ppo.num_steps_per_env * cfg.num_envs / dt


def in_turns(
    cfg: EnvCfg, iterations: int, seconds: float, ppo: PPOCfg, parts: dict
) -> tuple[float, float, float]:
    """The physics limit, the env step and the PPO loop, measured in turns: after each training iteration,
    `seconds` / `iterations` of the limit, then as long of the env step. This machine's physics speed drifts
    (measured: 5 s limits of 13.4k and of 22.7k env steps/s minutes apart, on an idle 2-core machine), so
    stages timed one after another gave ratios of 0.41-0.93 for one build; in turns all three share the drift.
    `parts` also gets each turn's own PPO-loop ratio (`train_ratio_turns`)."""
    burst = seconds / iterations
    limit = limit_stepper(cfg.robot, cfg.num_envs, cfg.decimation, cfg.action.bound, cfg.robot_cfg)
    env = env_stepper(cfg)
    per_it = ppo.num_steps_per_env * cfg.num_envs
    limits: list[tuple[int, float]] = []  # (steps, seconds) of each turn's limit burst
    envs: list[tuple[int, float]] = []
    ratios: list[float] = []

    def turn(iteration_s: float) -> None:
        limits.append(_timed(limit, burst))
        envs.append(_timed(env, burst))
        n, dt = limits[-1]
        ratios.append(per_it / iteration_s / (n * cfg.num_envs / dt))

    def sps(turns: list[tuple[int, float]]) -> float:
        return sum(n for n, _ in turns) * cfg.num_envs / sum(dt for _, dt in turns)

    train = train_sps(cfg, iterations, parts=parts, ppo=ppo, between=turn)
    parts["train_ratio_turns"] = ratios
    return sps(limits), sps(envs), train


def count_flops(trainer: Trainer) -> dict[str, float]:
    """Run one iteration, counting the networks' GFLOP in the rollout (every `act`, and `compute_returns`,
    where the critic's values over the rollout are computed: policies.cpu.deferred_values) and in the update."""
    from torch.utils.flop_counter import FlopCounterMode

    alg, counted = trainer.runner.alg, {"rollout": 0, "update": 0}

    def counting(name: str, fn):
        def run(*args, **kwargs):
            with FlopCounterMode(display=False) as fc:
                out = fn(*args, **kwargs)
            counted[name] += fc.get_total_flops()
            return out

        return run

    rollout, update = partial(counting, "rollout"), partial(counting, "update")
    with wrapped(alg, {"act": rollout, "compute_returns": rollout, "update": update}):
        trainer.run(iterations=1)
    return {f"{k}_gflop_per_it": v / 1e9 for k, v in counted.items()}


def sgemm_gflops(seconds: float = 1.0) -> float:
    """This machine's float32 matrix-product rate on all its threads, at a Transformer block's shapes
    (4096 tokens × 128 → 256): what a network's GFLOP cost at best here."""
    a, b = torch.randn(4096, 128), torch.randn(128, 256)
    n, dt = _timed(lambda: a @ b, seconds)
    return n * 2 * 4096 * 128 * 256 / dt / 1e9


def policy_cost(cfg: EnvCfg, iterations: int, ppo: PPOCfg, train: float, parts: dict) -> dict:
    """The MLP's training timed beside another policy family's, and where each one's time goes."""
    mlp_parts: dict = {}
    # the MLP at the sizes every task but the plain flat one trains (3 × 128, 4 × 4): the memory policies'
    # comparison is on the terrain grid (issue 17), where that is the MLP they stand beside
    mlp = train_sps(cfg, iterations, parts=mlp_parts, ppo=PPOCfg())
    gflops = sgemm_gflops()
    mlp_s = PPOCfg().num_steps_per_env * cfg.num_envs / mlp
    extra_gflop = sum(
        parts[f"{k}_gflop_per_it"] - mlp_parts[f"{k}_gflop_per_it"] for k in ("rollout", "update")
    )
    floor = mlp_s + extra_gflop / gflops
    return {
        "policy": ppo.policy,
        "policy_sizes": {k: getattr(ppo, k) for k in ("memory_dim", "blocks", "heads", "memory")},
        "mlp_train_sps": mlp,
        "policy_train_ratio": train / mlp,
        "mlp_collect_s_per_it": mlp_parts["collect_s_per_it"],
        "mlp_update_s_per_it": mlp_parts["update_s_per_it"],
        # the policy's extra seconds per iteration, split into the rollout's forwards and the update
        "extra_collect_s_per_it": parts["collect_s_per_it"] - mlp_parts["collect_s_per_it"],
        "extra_update_s_per_it": parts["update_s_per_it"] - mlp_parts["update_s_per_it"],
        "mlp_rollout_gflop_per_it": mlp_parts["rollout_gflop_per_it"],
        "mlp_update_gflop_per_it": mlp_parts["update_gflop_per_it"],
        "sgemm_gflops": gflops,
        # at best the policy's networks cost their GFLOP at the machine's matrix-product rate, on top of the
        # MLP's iteration: the ratio no implementation of these sizes beats on this machine
        "policy_floor_s_per_it": floor,
        "ratio_ceiling_at_sgemm_rate": mlp_s / floor,
    }


def run_bench(
    robot: str = "quadruped",
    num_envs: int = 512,
    seconds: float = 5.0,
    iterations: int = 6,
    viewer: bool = False,
    record: bool = False,
    clients: int = 1,
    terrain: bool = False,
    robot_cfg: str | None = None,
    ppo: PPOCfg | None = None,
) -> dict:
    """With `ppo` of another policy family, `train_sps` is that policy's and `mlp_train_sps` the MLP's, both
    timed in this run on the same task (the height scan on for both when that policy reads it)."""
    if num_envs <= 0:
        raise ValueError(f"the number of worlds must be positive, got {num_envs}")
    desc = get_robot(robot, robot_cfg)
    cfg = EnvCfg(robot=robot, robot_cfg=robot_cfg, num_envs=num_envs, gait=default_gait(desc.num_feet))
    ppo = ppo or PPOCfg.for_task(cfg)
    cfg.height_scan = ppo.height_scan
    cfg.validate()
    standing = limit_sps(robot, num_envs, cfg.decimation, seconds, robot_cfg=robot_cfg)
    parts: dict = {}
    lim, env, train = in_turns(cfg, iterations, seconds, ppo, parts)
    per_it = ppo.num_steps_per_env * num_envs
    res = {
        "limit_sps": lim,
        "env_sps": env,
        "train_sps": train,
        "num_envs": num_envs,
        "robot": desc.name,
        "limit_standing_sps": standing,
        "env_ratio": env / lim,
        "train_ratio": train / lim,
        **parts,
        # the physics of one iteration at the limit, and what the update alone leaves of the ratio
        "physics_s_per_it": per_it / lim,
        "update_share": parts["update_s_per_it"] / (per_it / train),
        "ratio_ceiling_with_this_update": (per_it / lim) / (per_it / lim + parts["update_s_per_it"]),
    }
    if ppo.policy != "mlp":
        res |= policy_cost(cfg, iterations, ppo, train, parts)
    if terrain:
        res |= terrain_bench(robot, num_envs, seconds, iterations)
    if record:
        res["record_train_sps"] = train_sps(cfg, iterations, record=True)
        res["record_ratio"] = res["record_train_sps"] / train
    if viewer:
        res["viewer_train_sps"], info = viewer_train_sps(cfg, iterations)
        res["viewer_ratio"] = res["viewer_train_sps"] / train
        res["viewer_ratio_alternating"] = res["viewer_train_sps"] / info["viewer_alone_sps"]
        res.update(info)
        if clients > 1:
            sps, info = viewer_train_sps(cfg, iterations, clients=clients)
            res[f"viewer{clients}_train_sps"] = sps
            res[f"viewer{clients}_ratio"] = sps / train
            res[f"viewer{clients}_ratio_alternating"] = sps / info["viewer_alone_sps"]
            res |= {f"viewer{clients}_{k.removeprefix('viewer_')}": v for k, v in info.items()}
            res["clients"] = clients
    return res


def print_bench(res: dict) -> None:
    lim = res["limit_sps"]
    print(
        f"physics limit : {lim:10.0f} env steps/s  (random targets; {res['limit_standing_sps']:.0f} standing still)"
    )
    print(f"env step      : {res['env_sps']:10.0f} env steps/s  ({res['env_sps'] / lim:.2f} × limit)")
    print(f"PPO loop      : {res['train_sps']:10.0f} env steps/s  ({res['train_sps'] / lim:.2f} × limit)")
    print(
        f"  per iteration: rollout {res['collect_s_per_it']:.3f} s (physics at the limit"
        f" {res['physics_s_per_it']:.3f} s), update {res['update_s_per_it']:.3f} s"
        f" ({100 * res['update_share']:.0f} %); with this update the ratio cannot pass"
        f" {res['ratio_ceiling_with_this_update']:.2f}"
    )
    turns = res.get("train_ratio_turns") or []
    if turns:
        print(
            f"  timed in turns with the limit, one after each iteration: ratios {min(turns):.2f}-{max(turns):.2f}"
            f" (median {float(np.median(turns)):.2f})"
        )
    if "mlp_train_sps" in res:
        print(
            f"MLP PPO loop  : {res['mlp_train_sps']:10.0f} env steps/s  ({res['policy']} keeps"
            f" {res['policy_train_ratio']:.2f} × the MLP's; {res['policy_sizes']})"
        )
        print(
            f"  {res['policy']} costs {res['extra_collect_s_per_it']:+.3f} s per iteration in the rollout and"
            f" {res['extra_update_s_per_it']:+.3f} s in the update beside the MLP's"
            f" {res['mlp_collect_s_per_it']:.3f} s and {res['mlp_update_s_per_it']:.3f} s"
        )
        print(
            f"  its networks do {res['rollout_gflop_per_it']:.1f} GFLOP per iteration in the rollout and"
            f" {res['update_gflop_per_it']:.1f} in the update (the MLP's {res['mlp_rollout_gflop_per_it']:.1f}"
            f" and {res['mlp_update_gflop_per_it']:.1f}); at this machine's {res['sgemm_gflops']:.0f} GFLOP/s"
            f" of matrix products the ratio cannot pass {res['ratio_ceiling_at_sgemm_rate']:.2f}"
        )
    if "terrain_limit_sps" in res:
        t = res["terrain_limit_sps"]
        print(
            f"grid limit    : {t:10.0f} env steps/s  ({t / lim:.2f} × the flat limit; the default terrain grid)"
        )
        print(
            f"grid env step : {res['terrain_env_sps']:10.0f} env steps/s  ({res['terrain_env_ratio']:.2f} × grid limit)"
        )
        print(
            f"grid PPO loop : {res['terrain_train_sps']:10.0f} env steps/s  ({res['terrain_train_ratio']:.2f} × grid limit)"
        )
        print(
            f"DR fields     : {res['dr_fields_limit_sps']:10.0f} env steps/s  (per-world model fields cost the physics"
            f" {100 * res['dr_fields_cost']:.0f} %); DR env step {res['dr_env_sps']:.0f} ({res['dr_env_ratio']:.2f} × grid limit)"
        )
    if "record_train_sps" in res:
        r = res["record_train_sps"]
        print(f"PPO + record  : {r:10.0f} env steps/s  ({res['record_ratio']:.2f} × PPO alone)")
    if "viewer_train_sps" in res:
        v = res["viewer_train_sps"]
        print(
            f"PPO + viewer  : {v:10.0f} env steps/s  ({res['viewer_ratio']:.2f} × PPO alone; "
            f"{res['viewer_ratio_alternating']:.2f} × the same lab with its stream paused, alternating; "
            f"{res['viewer_fps']:.0f} frames/s streamed to a headless client, {res['viewer_stream_cores']:.2f} cores)"
        )
    n = res.get("clients", 1)
    if n > 1:
        v = res[f"viewer{n}_train_sps"]
        print(
            f"PPO + {n} pages: {v:10.0f} env steps/s  ({res[f'viewer{n}_ratio']:.2f} × PPO alone; "
            f"{res[f'viewer{n}_ratio_alternating']:.2f} alternating; {res[f'viewer{n}_fps']:.0f} frames/s, "
            f"{res[f'viewer{n}_stream_cores']:.2f} cores, {res[f'viewer{n}_client_mb_per_s']:.2f} MB/s per page)"
        )
    for p in ("viewer", f"viewer{n}") if n > 1 else ("viewer",):
        if f"{p}_lab_cores" in res:
            print(
                f"  {'1 page' if p == 'viewer' else f'{n} pages'}, streaming vs paused: rollout"
                f" {res[f'{p}_rollout_s_per_it']:.3f} vs {res[f'{p}_alone_rollout_s_per_it']:.3f} s, update"
                f" {res[f'{p}_update_s_per_it']:.3f} vs {res[f'{p}_alone_update_s_per_it']:.3f} s per iteration;"
                f" the lab's process {res[f'{p}_lab_cores']:.2f} vs {res[f'{p}_alone_lab_cores']:.2f} cores,"
                f" the pages' {res[f'{p}_pages_cores']:.3f}"
            )
