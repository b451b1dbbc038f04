"""`leglab eval`, `export`, `sim2sim` and `bench`: what a trained run does, and how fast leglab runs."""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Literal

import tyro

from ..core.config import EnvCfg
from ..policies.evaluate import EvalCommand
from ..policies.ppo_cfg import PPOCfg
from .train_cmd import override_robot, policy_sizes


@dataclass
class Eval:
    """Run the latest checkpoint of a run on fresh worlds under a fixed command."""

    run_dir: Path
    command: Annotated[EvalCommand, tyro.conf.OmitArgPrefixes] = field(default_factory=EvalCommand)
    """--vx --vy --yaw --period-scale --amplitude-scale --gait --terrain --level --dr"""
    seconds: float = 20.0
    num_envs: int = 64
    gait_switch_every: float | None = None
    """also run the same worlds changing gait this often [s], through the run's gaits, and report
    switch_survival (and switch_vx_error, switch_contact_match, and switch_falls: how many worlds fell in
    each change, e.g. {"bound → pronk": 3}) beside the usual keys"""
    gait_change_phase: float | None = None
    """start gait changes at this phase of the gait [cycles, 0 ≤ P < 1] (ActionCfg.gait_change_phase)
    instead of as the run trained (the JSON's gait_change_phase says which held)"""
    checkpoint: Path | None = None
    """one of the run's checkpoints (e.g. RUN/model_600.pt) instead of its latest: where a curve was"""
    json: bool = False
    """print one JSON object as the last line"""
    robot: str | None = None
    """run the policy on this robot instead of the run's own (a built-in or an MJCF/URDF file, same joints)"""
    robot_cfg: Path | None = None
    """with --robot FILE: its override file"""

    def __call__(self) -> None:
        from ..core.terrain import check_terrain
        from ..policies.evaluate import evaluate

        override_robot(self.robot, self.robot_cfg)
        if self.command.terrain is not None:
            check_terrain(self.command.terrain, self.command.level)
        if self.num_envs <= 0:
            raise ValueError(f"--num-envs must be positive, got {self.num_envs}")
        if self.checkpoint is not None and not self.checkpoint.is_file():
            from ..policies.checkpoints import CheckpointError, list_checkpoints

            have = ", ".join(p.name for p in list_checkpoints(self.run_dir)) or "none"
            raise CheckpointError(f"no checkpoint {self.checkpoint}; {self.run_dir} holds: {have}")
        ck, phase = self.checkpoint, self.gait_change_phase
        res = evaluate(
            self.run_dir, self.command, self.seconds, self.num_envs, checkpoint=ck, gait_change_phase=phase
        )
        keys = ["vx_error", "vy_error", "yaw_error", "vx_mean", "survival", "contact_match"]
        if self.gait_switch_every is not None:
            sw = evaluate(
                self.run_dir, self.command, self.seconds, self.num_envs, checkpoint=ck,
                switch_every=self.gait_switch_every, gait_change_phase=phase,
            )  # fmt: skip
            res |= {f"switch_{k}": sw[k] for k in ("survival", "vx_error", "contact_match")}
            res |= {k: sw[k] for k in ("switch_every_s", "switch_gaits")}
            res["switch_falls"] = sw["falls_by_change"]
            keys += ["switch_survival", "switch_vx_error", "switch_contact_match"]
        if self.json:
            print(json.dumps(res))
        else:
            for k in keys:
                print(f"{k:>14}: {res[k]:.3f}")
            print(f"{'checkpoint':>14}: {res['checkpoint']}")


@dataclass
class Export:
    """Re-export a run's checkpoint to ONNX with its deploy contract, or print a file's contract (--show)."""

    run_dir: tyro.conf.Positional[Path | None] = None
    """the run folder (its latest checkpoint unless --checkpoint)"""
    out: Path | None = None
    """default: RUN/policy.onnx"""
    checkpoint: Path | None = None
    show: Path | None = None
    """print the contract of this ONNX file as tables instead"""

    def __call__(self) -> None:
        from ..deploy.metadata import format_table, read_metadata

        if self.show is not None:
            print(format_table(read_metadata(self.show)))
            return
        if self.run_dir is None:
            raise ValueError("give a run folder to export, or --show FILE")
        from ..policies.policy import export_run

        t0 = time.perf_counter()
        out = export_run(self.run_dir, self.out, self.checkpoint)
        print(
            f"wrote {out} ({time.perf_counter() - t0:.1f} s); `leglab export --show {out}` prints its contract"
        )


@dataclass
class Sim2sim:
    """Run RUN/policy.onnx in a plain single-world MuJoCo loop from its contract alone; compare with eval."""

    run_dir: tyro.conf.Positional[Path]
    """a run folder (its policy.onnx) or an .onnx file"""
    robot: Path | None = None
    """the model file to run it on (default: the file of the robot the contract names)"""
    command: Annotated[EvalCommand, tyro.conf.OmitArgPrefixes] = field(default_factory=EvalCommand)
    """--vx --vy --yaw --period-scale --amplitude-scale --gait"""
    seconds: float = 20.0
    num_envs: int = 8
    """worlds, run one after another in the one MjData"""
    allow_model_change: bool = False
    """run on a model whose hash differs from the contract's (with a warning)"""
    eval: bool = True
    """also run `leglab eval` under the same command and report eval_vx_error and the difference"""
    json: bool = False
    """print one JSON object as the last line"""

    def __call__(self) -> None:
        from dataclasses import asdict

        from ..deploy.metadata import read_metadata
        from ..deploy.sim2sim import sim2sim
        from ..policies.policy import run_env_cfg
        from ..robots import ROBOTS, get_robot

        if self.command.terrain not in (None, "flat"):
            raise ValueError("sim2sim runs on the model file's own ground; --terrain is not supported")
        onnx = self.run_dir if self.run_dir.suffix == ".onnx" else self.run_dir / "policy.onnx"
        meta = read_metadata(onnx)
        mjcf = self.robot
        if mjcf is not None and mjcf.suffix.lower() == ".urdf":
            mjcf = get_robot(str(mjcf)).xml  # a user's URDF: the model leglab built from it
        if mjcf is None:
            if meta["robot"]["name"] not in ROBOTS and (onnx.parent / "config.json").is_file():
                cfg = run_env_cfg(onnx.parent)  # a detected robot: the run's own file
                robot = get_robot(cfg.robot, cfg.robot_cfg)
            else:
                robot = get_robot(meta["robot"]["name"])
            mjcf = robot.mjcf if robot.mjcf else robot.xml
        cmd = {k: v for k, v in asdict(self.command).items() if k not in ("gait", "terrain", "level", "dr")}
        t0 = time.perf_counter()
        res = sim2sim(
            onnx,
            mjcf,
            cmd,
            self.command.gait,
            self.seconds,
            self.num_envs,
            allow_model_change=self.allow_model_change,
        )
        res["sim2sim_s"] = round(time.perf_counter() - t0, 2)
        if self.eval and onnx.parent.joinpath("config.json").is_file():
            from ..policies.evaluate import evaluate

            ckpt = onnx.parent / meta["policy"]["checkpoint"]
            ev = evaluate(
                onnx.parent, self.command, self.seconds, 64, checkpoint=ckpt if ckpt.is_file() else None
            )
            res["eval_vx_error"] = ev["vx_error"]
            res["vx_error_diff"] = res["vx_error"] - ev["vx_error"]
            res["eval_survival"] = ev["survival"]
        if self.json:
            print(json.dumps(res))
        else:
            for k in ("vx_error", "vy_error", "yaw_error", "vx_mean", "survival", "contact_match"):
                print(f"{k:>14}: {res[k]:.3f}")
            if "eval_vx_error" in res:
                print(
                    f"{'eval_vx_error':>14}: {res['eval_vx_error']:.3f} (difference {res['vx_error_diff']:+.3f})"
                )
            print(f"{'policy':>14}: {onnx} on {res['model']}")


@dataclass
class Bench:
    """Throughput in env steps/s: the physics limit, the env step, and the full PPO loop."""

    robot: str = "quadruped"
    """a built-in robot or an MJCF/URDF file (its physics limit is its own)"""
    robot_cfg: Path | None = None
    """with a robot file: its override file"""
    num_envs: int = 512
    seconds: float = 5.0
    """measuring time per stage [s]; the physics limit and the env step are timed in turns with the PPO
    iterations, this long in all"""
    iterations: int = 6
    """PPO iterations to time"""
    viewer: bool = False
    """also time training while the browser lab streams 16 worlds to a headless client"""
    clients: int = 1
    """with --viewer: also time it with this many headless pages, each on its own world
    (viewer<N>_train_sps beside train_sps)"""
    record: bool = False
    """also time training while session.rrd records 16 worlds at every step"""
    terrain: bool = False
    """also time the default terrain grid against its own physics limit (terrain_limit_sps), and what domain
    randomization's per-world fields cost"""
    browser: bool = False
    """only the page figures: frame rate and vx-slider latency in headless chromium, training alongside"""
    run_dir: Path | None = None
    """with --browser: play this run instead of training"""
    fixed_dpr: float | None = None
    """with --browser: open the page as URL/?fixedDpr=X (viser's render scale; 0.5 = half resolution)"""
    changes: int = 20
    """with --browser: vx changes timed for the slider latency"""
    msaa: bool = True
    """with --browser: let chromium multisample the page's WebGL canvas, as the page asks (--no-msaa: without)"""
    webgl: Literal["llvmpipe", "swiftshader"] = "llvmpipe"
    """with --browser: chromium's software WebGL renderer (Mesa's llvmpipe on EGL, or its own SwiftShader)"""
    policy: str = "mlp"
    """time this policy family's training (mlp, lstm, window, huwo, oracle); another than mlp is timed beside
    the MLP in the same run (mlp_train_sps; with --browser the MLP's page figures as mlp_*)"""
    memory_dim: int | None = None
    """a memory policy's latent width (LSTM hidden state, transformer embedding); default 128 (Table 1)"""
    blocks: int | None = None
    """transformer blocks; default 4 (Table 1)"""
    heads: int | None = None
    """attention heads; default 4 (Table 1)"""
    memory: int | None = None
    """steps a transformer reads back (Transformer-XL's memory, the window's length); default 8 (Table 1)"""
    json: bool = False

    def __call__(self) -> None:
        cfg = EnvCfg(
            robot=self.robot, robot_cfg=self.robot_cfg and str(self.robot_cfg), num_envs=self.num_envs
        )
        ppo = PPOCfg.for_task(cfg, self.policy, **policy_sizes(self))  # what `leglab train` would train
        if self.browser:
            from .bench.browser import browser_bench, print_browser_bench

            res = browser_bench(
                cfg,
                changes=self.changes,
                run_dir=self.run_dir,
                fixed_dpr=self.fixed_dpr,
                msaa=self.msaa,
                webgl=self.webgl,
                ppo=ppo,
            )
            print_browser_bench(res)
        else:
            from .bench.throughput import print_bench, run_bench

            if self.clients < 1:
                raise ValueError(f"--clients must be at least 1, got {self.clients}")
            res = run_bench(
                self.robot,
                self.num_envs,
                self.seconds,
                self.iterations,
                self.viewer,
                self.record,
                self.clients,
                self.terrain,
                self.robot_cfg and str(self.robot_cfg),
                ppo,
            )
            print_bench(res)
        if self.json:
            print(json.dumps(res))
