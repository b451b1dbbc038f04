"""`leglab train`, and the task flags it shares with `leglab serve`."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from ..core.config import ACTIONS, ActionCfg, EnvCfg
from ..core.terrain.levels import LevelCfg
from ..policies.evaluate import EvalCommand
from ..policies.ppo_cfg import PPOCfg
from . import overrides


@dataclass
class Task:
    """The task flags `train` and `serve` share; defaults and checks are EnvCfg's own."""

    robot: str = EnvCfg.robot
    """a built-in robot (`leglab robots` lists them) or an MJCF/URDF file, whose legs are detected"""
    robot_cfg: Path | None = None
    """with a robot file: an override file (`leglab robots inspect FILE` writes one to edit)"""
    gait: str | None = None
    """gait id (stand, step, trot, pace, bound, pronk for a quadruped; stand, step, walk, level_walk, march,
    jump, hop for a biped; stand, step, walk for other leg counts); default trot, or walk without one"""
    gaits: tuple[str, ...] = ()
    """train one gait-conditioned policy over these gaits, drawn per world (e.g. --gaits step trot pace
    bound pronk); the page's gait dropdown then switches its gait live"""
    action: str = ActionCfg.kind
    """instruction (feedforward + bounded feedback) or joint (baseline)"""
    terrain: str = EnvCfg.terrain
    """flat, rock, moss, snow, sand, rough (presets); a terrain type (slope_up, slope_down, rough, stairs_up,
    stairs_down, obstacles, waves, gravel, stones) at --level; or grid: the mixed grid with the level
    curriculum"""
    level: int | None = None
    """the level (0-9) of a single terrain type"""
    dr: bool = False
    """domain randomization (seed 002's Table 3: friction, restitution, masses, CoM, gains, delay, pushes,
    sensor noise)"""
    curriculum: Literal["standard", "fair"] = "standard"
    """with --terrain grid: the standard level rule, or with its four fixes on (see core.terrain.levels)"""
    num_envs: int = EnvCfg.num_envs
    """parallel worlds"""
    seed: int = EnvCfg.seed
    policy: str = "mlp"
    """the policy family: mlp, lstm, window (a BERT-like transformer over the last 8 steps), huwo (seed 002's
    Transformer-XL actor-critic with a world model) or oracle (an MLP that also sees the privileged state)"""
    no_estimator: bool = False
    """huwo without its dynamics model ("w/o estimator" of seed 002 §4.1)"""
    no_regression: bool = False
    """huwo without its latent regression ("w/o regression")"""
    no_wm: bool = False
    """huwo without either ("w/o wm"): the Transformer-XL actor-critic alone"""
    height_scan: bool | None = None
    """give the critic (and an oracle's actor) the ground's heights around the feet; default: on for oracle
    and huwo"""
    height_map: bool = False
    """a perceptive policy: the actor sees the ground's height on a grid around the trunk (seed 003's terrain
    samples); off, it walks blind"""
    hidden_dims: tuple[int, ...] | None = None
    """widths of the actor's and the critic's hidden layers (mlp, oracle, and lstm's layers after its memory);
    default 64 64 64 for an MLP on the plain trot (the built-in quadruped, one gait, a preset ground, no DR),
    else 128 128 128"""
    memory_dim: int | None = None
    """a memory policy's latent width (LSTM hidden state, transformer embedding); default 128 (Table 1)"""
    blocks: int | None = None
    """transformer blocks; default 4 (Table 1)"""
    heads: int | None = None
    """attention heads; default 4 (Table 1)"""
    memory: int | None = None
    """steps a transformer reads back (Transformer-XL's memory, the window's length); default 8 (Table 1)"""
    gait_experts: bool = False
    """with --gaits (two or more): one MLP per gait in the actor and the critic, the gait one-hot choosing
    which acts, so the gaits do not share weights (mlp and oracle)"""
    set: tuple[str, ...] = ()
    """config fields the flags above do not reach, KEY=VALUE with KEY under env. (core.config.EnvCfg) or ppo.
    (policies.ppo_cfg.PPOCfg) and VALUE in JSON, applied after the flags: `--set
    env.commands.gait_change_share=0.5 ppo.num_mini_batches=8`; the run's config.json records them"""

    def ppo_cfg(self, env: EnvCfg | None = None) -> PPOCfg:
        """PPO for this task (`PPOCfg.for_task` on `env`, by default this task's `env_cfg()`) with the flags'
        sizes."""
        ablations = (self.no_estimator, self.no_regression, self.no_wm)
        if any(ablations) and self.policy != "huwo":
            raise ValueError("--no-estimator, --no-regression and --no-wm ablate huwo: add --policy huwo")
        env = env or self.env_cfg()
        if self.gait_experts and len(env.commands.gaits) < 2:
            raise ValueError("--gait-experts gives each gait of --gaits its own MLP: name two gaits or more")
        ppo = PPOCfg.for_task(
            env,
            self.policy,
            estimator=not (self.no_estimator or self.no_wm),
            regression=not (self.no_regression or self.no_wm),
            **policy_sizes(self),
            **hidden_layers(self.hidden_dims, self.policy),
            **({"gait_experts": True} if self.gait_experts else {}),
        )
        return overrides.apply(ppo, overrides.parse(self.set)["ppo"], "ppo")

    def run_name(self, name: str) -> str:
        """A run folder's last part: the action or method, then the policy family unless it is the MLP."""
        ablation = "_no_wm" if self.no_wm else "_no_estimator" if self.no_estimator else ""
        ablation += "_no_regression" if self.no_regression and not self.no_wm else ""
        return name if self.policy == "mlp" else f"{name}_{self.policy}{ablation}"

    def env_cfg(self) -> EnvCfg:
        if self.num_envs <= 0:
            raise ValueError(f"--num-envs must be positive, got {self.num_envs}")
        if self.action not in ACTIONS:
            raise ValueError(f"unknown action {self.action!r}; valid actions: {', '.join(ACTIONS)}")
        from ..core.gaits import default_gait
        from ..robots import get_robot

        gait = self.gait or default_gait(get_robot(self.robot, self.robot_cfg).num_feet)
        cfg = EnvCfg(
            robot=self.robot,
            robot_cfg=str(self.robot_cfg) if self.robot_cfg else None,
            gait=gait,
            num_envs=self.num_envs,
            seed=self.seed,
            action=ActionCfg(kind=self.action),
            terrain=self.terrain,
            terrain_level=self.level,
        )
        cfg.dr.enabled = self.dr
        if self.curriculum == "fair":
            cfg.curriculum = LevelCfg.fair()
        cfg.commands.gaits = tuple(self.gaits)
        cfg.height_scan = (
            PPOCfg(policy=self.policy).height_scan if self.height_scan is None else self.height_scan
        )
        cfg.height_map = self.height_map
        overrides.apply(cfg, overrides.parse(self.set)["env"], "env")
        cfg.validate()
        return cfg


@dataclass
class Train(Task):
    """Train a policy with rsl_rl PPO; checkpoints and config go to the run folder."""

    method: str = "inl"
    """inl (instruction learning), mimic (imitation with a mimic reward), bc_curriculum (seed 001), or
    inl_fixed_start (INL under seed 001's fixed-command first stage); the imitation methods use the joint action"""
    minutes: float | None = None
    """wall-clock budget [min]; the default budget is 3 minutes"""
    iterations: int | None = None
    """iteration budget (instead of --minutes)"""
    env_steps: int | None = None
    """budget in env steps, all worlds together (instead of --minutes): training stops at the first
    iteration boundary at or past it, and a resumed run counts the steps it already had"""
    run_dir: Path | None = None
    """default: runs/<robot>_<gait>_<action>"""
    resume: bool = False
    """continue from the latest checkpoint in the run folder"""
    no_record: bool = False
    """do not write session.rrd"""
    record_hz: float = 10.0
    """frames per simulated second recorded of the shown worlds (50 = every env step)"""
    record_max_gb: float = 2.0
    """cap on the recording [GB]: it is written in 4 parts of a quarter each, the oldest after the first
    removed as new ones start"""
    teacher: Path | None = None
    """distil this run's policy (a privileged teacher, e.g. one trained with --policy oracle) into a
    proprioceptive student of --policy lstm, window or huwo, RMA-style: the student clones the teacher's
    actions and regresses its latent; both are then evaluated on the same task (teacher_comparison.json)"""

    def __call__(self) -> None:
        from ..core.recording import fresh_session_path
        from ..policies.methods import get_method
        from ..policies.train import Trainer, default_run_dir
        from ..robots import get_robot
        from .lab.session import SHOWN_WORLDS, follow_training, record_session

        if sum(x is not None for x in (self.minutes, self.iterations, self.env_steps)) > 1:
            raise ValueError("give one of --minutes, --iterations or --env-steps")
        if self.env_steps is not None and self.env_steps <= 0:
            raise ValueError(f"--env-steps must be positive, got {self.env_steps}")
        if self.minutes is not None and self.minutes <= 0:
            raise ValueError(f"--minutes must be positive, got {self.minutes}")
        cfg = self.env_cfg()
        ppo = self.ppo_cfg(cfg)
        get_method(self.method)
        name = self.run_name(self.action if self.method == "inl" else self.method)
        if self.teacher is not None:
            from ..policies.distill import teacher_run

            if not ppo.recurrent:
                raise ValueError("--teacher trains a student with memory: add --policy lstm, window or huwo")
            teacher_env = EnvCfg.from_dict(teacher_run(self.teacher)[0]["env"])
            # what the teacher observes decides the observation layout: take it from the teacher's task
            cfg.height_scan, cfg.dr.enabled = teacher_env.height_scan, teacher_env.dr.enabled
            name = f"{name}_student"
        robot = get_robot(cfg.robot, cfg.robot_cfg).name
        run_dir = self.run_dir or default_run_dir(robot, cfg.gait_label, name)
        minutes = self.minutes
        if self.iterations is None and self.env_steps is None and minutes is None:
            minutes = 3.0
        trainer = Trainer(cfg, ppo, run_dir, resume=self.resume, method=self.method, teacher=self.teacher)
        rrd = None if self.no_record else fresh_session_path(run_dir)
        stream, recorder = record_session(
            trainer.env,
            rrd,
            SHOWN_WORLDS,
            f"```json\n{trainer.config_text}\n```",
            self.record_hz,
            self.record_max_gb,
        )
        follow_training(trainer, stream, recorder)
        if trainer.resumed_from:
            print(f"resuming from {trainer.resumed_from}")
        gait = "+".join(self.gaits) if self.gaits else cfg.gait
        print(
            f"training {robot} {gait} ({name}, {self.policy} policy) with {self.num_envs} worlds → {run_dir}"
        )
        try:
            ckpt = trainer.run(minutes=minutes, iterations=self.iterations, env_steps=self.env_steps)
        finally:
            if recorder is not None:
                recorder.close()
        onnx = run_dir / "policy.onnx"
        print(f"saved {ckpt} and {onnx}; unstable worlds reset: {trainer.env.unstable_count}")
        if self.teacher is not None:
            compare_with_teacher(run_dir, self.teacher, cfg)


def compare_with_teacher(run_dir: Path, teacher: Path, cfg: EnvCfg, seconds: float = 10.0) -> dict:
    """The student and its teacher on the same evaluation (the student's task at vx 0.5 m/s), written to
    RUN/teacher_comparison.json."""
    from ..policies.evaluate import evaluate

    cmd = EvalCommand(vx=0.5, terrain=cfg.terrain, level=cfg.terrain_level, dr=cfg.dr.enabled)
    keys = ("vx_error", "yaw_error", "survival", "contact_match")
    res = {"command": {"vx": 0.5, "terrain": cfg.terrain, "level": cfg.terrain_level, "dr": cfg.dr.enabled}}
    for who, path in (("student", run_dir), ("teacher", Path(teacher))):
        r = evaluate(path, cmd, seconds, 32)
        res[who] = {"run": str(path)} | {k: r[k] for k in keys}
        print(f"{who}: " + ", ".join(f"{k} {r[k]:.3f}" for k in keys))
    (run_dir / "teacher_comparison.json").write_text(json.dumps(res, indent=2))
    return res


def policy_sizes(flags) -> dict[str, int]:
    """The memory policy sizes a command's flags set (the rest keep PPOCfg's defaults); each must be positive."""
    out = {}
    for k in ("memory_dim", "blocks", "heads", "memory"):
        v = getattr(flags, k)
        if v is not None:
            if v <= 0:
                raise ValueError(f"--{k.replace('_', '-')} must be positive, got {v}")
            out[k] = v
    if out.get("memory_dim", 128) % out.get("heads", 4):
        raise ValueError("--memory-dim must be a multiple of --heads (each head takes an equal share)")
    return out


def hidden_layers(dims: tuple[int, ...] | None, policy: str) -> dict:
    """--hidden-dims as a PPOCfg override (none where not given); each width must be positive, and the
    transformers (window, huwo) have no such layers to size."""
    if dims is None:
        return {}
    if policy in ("window", "huwo"):
        raise ValueError(
            f"--hidden-dims sizes mlp, oracle and lstm; {policy} is sized by --memory-dim and --blocks"
        )
    if not dims or any(d <= 0 for d in dims):
        raise ValueError(f"--hidden-dims takes one or more positive widths, got {' '.join(map(str, dims))!r}")
    return {"hidden_dims": list(dims)}


def override_robot(robot: str | None, robot_cfg: Path | None) -> None:
    """A run command's --robot: the run's policy plays on that robot (see policies.policy.ROBOT_OVERRIDE)."""
    from ..policies.policy import ROBOT_OVERRIDE

    if robot is None:
        if robot_cfg is not None:
            raise ValueError("--robot-cfg needs --robot FILE")
        return
    from ..robots import get_robot

    get_robot(robot, robot_cfg)  # an unknown name or a bad file is an error before anything loads
    ROBOT_OVERRIDE.update(robot=robot, robot_cfg=str(robot_cfg) if robot_cfg else None)
