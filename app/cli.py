"""The `leglab` command line. With no arguments it runs the live lab (`leglab serve`)."""

from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Literal

import tyro

from ..core.config import ACTIONS, ActionCfg, EnvCfg
from ..core.terrain.levels import LevelCfg
from ..policies.checkpoints import CheckpointError
from ..policies.evaluate import EvalCommand
from ..policies.ppo_cfg import PPOCfg
from .robots_cmd import Robots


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
    """with --terrain grid: the standard level rule, or with its three fixes on (see core.terrain.levels)"""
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
    memory_dim: int | None = None
    """a memory policy's latent width (LSTM hidden state, transformer embedding); default 128 (Table 1)"""
    blocks: int | None = None
    """transformer blocks; default 4 (Table 1)"""
    heads: int | None = None
    """attention heads; default 4 (Table 1)"""
    memory: int | None = None
    """steps a transformer reads back (Transformer-XL's memory, the window's length); default 8 (Table 1)"""

    def ppo_cfg(self) -> PPOCfg:
        ablations = (self.no_estimator, self.no_regression, self.no_wm)
        if any(ablations) and self.policy != "huwo":
            raise ValueError("--no-estimator, --no-regression and --no-wm ablate huwo: add --policy huwo")
        return PPOCfg.for_policy(
            self.policy,
            estimator=not (self.no_estimator or self.no_wm),
            regression=not (self.no_regression or self.no_wm),
            **policy_sizes(self),
        )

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
        from .lab.live import SHOWN_WORLDS, follow_training, record_session

        if sum(x is not None for x in (self.minutes, self.iterations, self.env_steps)) > 1:
            raise ValueError("give one of --minutes, --iterations or --env-steps")
        if self.env_steps is not None and self.env_steps <= 0:
            raise ValueError(f"--env-steps must be positive, got {self.env_steps}")
        if self.minutes is not None and self.minutes <= 0:
            raise ValueError(f"--minutes must be positive, got {self.minutes}")
        cfg, ppo = self.env_cfg(), self.ppo_cfg()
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
    switch_survival (and switch_vx_error, switch_contact_match) beside the usual keys"""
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
        res = evaluate(self.run_dir, self.command, self.seconds, self.num_envs)
        keys = ["vx_error", "vy_error", "yaw_error", "vx_mean", "survival", "contact_match"]
        if self.gait_switch_every is not None:
            sw = evaluate(
                self.run_dir, self.command, self.seconds, self.num_envs, switch_every=self.gait_switch_every
            )
            res |= {f"switch_{k}": sw[k] for k in ("survival", "vx_error", "contact_match")}
            res |= {k: sw[k] for k in ("switch_every_s", "switch_gaits")}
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
    """measuring time per stage [s]"""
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
        ppo = PPOCfg.for_policy(self.policy, **policy_sizes(self))
        if self.browser:
            from .bench.browser import browser_bench, print_browser_bench

            cfg = EnvCfg(
                robot=self.robot, robot_cfg=self.robot_cfg and str(self.robot_cfg), num_envs=self.num_envs
            )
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


@dataclass
class Serve(Task):
    """The live lab: train the default quadruped in the browser, or play a trained run (--run-dir)."""

    run_dir: Path | None = None
    """play this run's latest checkpoint instead of training (play mode simulates only the shown worlds)"""
    host: str = "127.0.0.1"
    """interface to listen on; the default serves this machine only"""
    port: int = 8080
    shown: int = 16
    """worlds drawn in the browser"""
    minutes: float | None = None
    """stop training after this long and play the result; default: train until stopped"""
    runs: Path = Path("runs")
    """the runs folder: checkpoints the page can pick come only from here"""
    no_record: bool = False
    """do not write session.rrd"""
    record_hz: float | None = None
    """frames per simulated second recorded (default: 10 while training, every step while playing)"""
    record_max_gb: float = 2.0
    """cap on the recording [GB], kept in 4 parts (the oldest after the first removed as new ones start)"""
    view_only: bool = False
    """every page can watch, none can change commands, checkpoints or the run"""
    token: str | None = None
    """pages must type this into their `token` field to change anything (generated when --host is not
    loopback)"""
    stream_cpu: float = 0.1
    """share of this machine's CPU (all cores) the pages' stream may use; beyond it the frame rate falls
    (to 8 Hz at worst) so that pages do not slow training; 1 = no bound"""

    def __call__(self) -> None:
        from .lab.access import Access
        from .lab.serve import serve

        if self.shown <= 0:
            raise ValueError(f"--shown must be positive, got {self.shown}")
        if not 0.0 < self.stream_cpu <= 1.0:
            raise ValueError(
                f"--stream-cpu is a share of the machine's CPU, in (0, 1]; got {self.stream_cpu}"
            )
        cfg = self.env_cfg()
        serve(
            cfg,
            self.run_dir,
            self.host,
            self.port,
            self.shown,
            self.minutes,
            self.runs,
            not self.no_record,
            self.record_hz,
            self.record_max_gb,
            Access.for_host(self.host, self.view_only, self.token),
            self.ppo_cfg(),
            self.stream_cpu,
        )


@dataclass
class Play:
    """Play a trained run in the browser lab (the same as `leglab serve --run-dir DIR`)."""

    run_dir: tyro.conf.Positional[Path]
    host: str = "127.0.0.1"
    port: int = 8080
    shown: int = 16
    runs: Path = Path("runs")
    no_record: bool = False
    """do not write session.rrd"""
    record_max_gb: float = 2.0
    view_only: bool = False
    token: str | None = None
    robot: str | None = None
    """play on this robot instead of the run's own (a built-in or an MJCF/URDF file, same joints)"""
    robot_cfg: Path | None = None

    def __call__(self) -> None:
        override_robot(self.robot, self.robot_cfg)
        Serve(
            run_dir=self.run_dir,
            host=self.host,
            port=self.port,
            shown=self.shown,
            runs=self.runs,
            no_record=self.no_record,
            record_max_gb=self.record_max_gb,
            view_only=self.view_only,
            token=self.token,
        )()


@dataclass
class Replay:
    """Open a recorded session (.rrd) in the browser lab: timeline, seek, speed; commands read-only."""

    file: tyro.conf.Positional[Path]
    host: str = "127.0.0.1"
    port: int = 8080

    def __call__(self) -> None:

        from ..core.recording import read_recording
        from .lab.replay import ReplaySource
        from .lab.viewer import Viewer, check_port

        check_port(self.host, self.port)
        source = ReplaySource(read_recording(self.file))
        viewer = Viewer(source, host=self.host, port=self.port)
        source.start()
        viewer.start()
        print(
            f"leglab replay: {viewer.url}  ({len(source.frames)} frames, {source.duration:.1f} s of {self.file})"
        )
        try:
            while True:
                time.sleep(0.5)
        except KeyboardInterrupt:
            pass
        finally:
            viewer.stop()
            source.shutdown()


@dataclass
class Render:
    """Render a policy (--run-dir) or a recording (--rrd) offscreen to MP4 or PNG; no display or GPU needed."""

    out: Path
    """video.mp4 (or .gif/.webm), or frame.png for a still"""
    run_dir: Path | None = None
    rrd: Path | None = None
    seconds: float = 5.0
    width: int = 640
    height: int = 480
    command: Annotated[EvalCommand, tyro.conf.OmitArgPrefixes] = field(default_factory=EvalCommand)
    """--vx --vy --yaw --period-scale --amplitude-scale --gait"""
    world: int = 0
    """which shown world of a recording"""
    robot: str | None = None
    """with --run-dir: render the policy on this robot instead of the run's own (same joints)"""
    robot_cfg: Path | None = None

    def __call__(self) -> None:
        from .outputs.render import render_policy, render_recording

        override_robot(self.robot, self.robot_cfg)
        if (self.run_dir is None) == (self.rrd is None):
            raise ValueError("give exactly one of --run-dir or --rrd")
        if self.width <= 0 or self.height <= 0:
            raise ValueError("--width and --height must be positive")
        if self.rrd is not None:
            out = render_recording(self.rrd, self.out, self.width, self.height, self.world, self.seconds)
        else:
            out = render_policy(self.run_dir, self.out, self.seconds, self.width, self.height, self.command)
        print(f"wrote {out}")


@dataclass
class ExportHtml:
    """Write one self-contained HTML page of a recorded scene (viser's scene serializer); opens offline."""

    file: tyro.conf.Positional[Path]
    out: Path = Path("page.html")
    fps: float = 25.0
    max_seconds: float = 60.0

    def __call__(self) -> None:
        from .outputs.export_html import export_html

        print(f"wrote {export_html(self.file, self.out, self.fps, self.max_seconds)}")


@dataclass
class Report:
    """Write a report: `leglab report gaits` trains and compares INL and two IML baselines (reports/gaits/);
    `leglab report terrain` trains the INL trot on the terrain grid with the level curriculum and DR, and
    evaluates it on every terrain type (reports/terrain/); `leglab report bennett` trains seed 003's Bennett
    quadruped and writes its flat target, its top speed on rough ground and its Fig. 14 (reports/bennett/);
    `leglab report huwo` trains seed 002's comparison set (mlp, lstm, window, huwo, oracle and huwo's three
    ablations) for one budget each on the terrain grid and writes its Fig. 4, 5, 6 and 10 (reports/huwo/)."""

    name: tyro.conf.Positional[Literal["gaits", "terrain", "bennett", "huwo"]]
    quick: bool = False
    """a smoke-sized budget that finishes within 10 minutes on 2 cores (gaits: 1 seed, 40 iterations × 256
    worlds; terrain: 6 iterations × 128 worlds, levels 0 and 9)"""
    env_steps: int | None = None
    """terrain, bennett, huwo: the training budget in env steps (default 20 M, the issues' target; huwo: 1 M per
    method)"""
    seed: int = 0
    """terrain, bennett: the training seed"""
    seeds: int | None = None
    """seeds per method on trot (default 3; --quick 1)"""
    out: Path | None = None
    """default reports/<name>"""
    runs: Path | None = None
    """where the report's training runs live (default runs/report_<name>, or runs/report_<name>_quick)"""
    iterations: int | None = None
    """override the PPO iterations per run"""
    num_envs: int | None = None
    """override the worlds per run"""
    gaits: tuple[str, ...] | None = None
    """only these gaits (trot is always needed)"""
    methods: tuple[str, ...] | None = None
    """only these methods: inl, mimic, bc_curriculum, inl_fixed_start (gaits); mlp, lstm, window, huwo, oracle,
    huwo_no_estimator, huwo_no_regression, huwo_no_wm (huwo)"""
    robot: str = "quadruped"
    """huwo: the robot every method trains, a built-in (`leglab robots`) or an MJCF/URDF file; it walks its
    default gait (trot, or walk without one)"""
    table1: bool = False
    """huwo: the transformers at Table 1's sizes (128 wide, 4 blocks) instead of the report's 64 × 2"""
    iml_factor: int = 1
    """train the IML baselines this many times INL's iterations (a ratio up to it can then be measured)"""
    iml_seeds: int | None = None
    """seeds per IML baseline (default: --seeds); fewer fit their longer runs into one session"""
    gait_factor: int | None = None
    """train the gaits other than trot this many times trot's iterations (default 2; --quick 1)"""
    blind: bool = False
    """terrain: train and evaluate a blind policy (no height map in its observation)"""
    conditioned_factor: int | None = None
    """train the gait-conditioned policy (one for every gait) this many times trot's iterations (default 6;
    --quick 1)"""

    def __call__(self) -> None:
        from .outputs.report import ReportPlan, command_line, run_report

        if self.blind and self.name != "terrain":
            raise ValueError(f"--blind applies to `report terrain`, not `report {self.name}`")
        if self.robot != "quadruped" and self.name != "huwo":
            raise ValueError(f"--robot applies to `report huwo`; `report {self.name}` has its own robot")
        out = self.out or Path("reports") / self.name
        runs = self.runs or Path("runs") / (
            f"report_{self.name}_quick" if self.quick else f"report_{self.name}"
        )
        if self.name == "bennett":
            from .bench.throughput import limit_sps
            from .outputs.bennett_report import BennettPlan, run_bennett_report

            plan = BennettPlan.make(self.quick, self.env_steps, self.num_envs, self.seed)
            lim = limit_sps("bennett", plan.num_envs, EnvCfg.decimation, 3.0, bound=ActionCfg.bound)
            run_bennett_report(plan, out, runs, command_line(ARGV), lim)
            return
        if self.name == "huwo":
            from .bench.throughput import limit_sps
            from .outputs.huwo_report import HuwoPlan, run_huwo_report

            plan = HuwoPlan.make(
                self.quick, self.env_steps, self.num_envs, self.seed, self.methods, self.table1, self.robot
            )
            lim = limit_sps(plan.robot, plan.num_envs, EnvCfg.decimation, 3.0, bound=ActionCfg.bound)
            run_huwo_report(plan, out, runs, command_line(ARGV), lim)
            return
        if self.name == "terrain":
            from .bench.throughput import limit_sps
            from .outputs.terrain_report import TerrainPlan, run_terrain_report

            plan = TerrainPlan.make(self.quick, self.env_steps, self.num_envs, self.seed, self.blind)
            lim = limit_sps("quadruped", plan.num_envs, EnvCfg.decimation, 3.0, bound=ActionCfg.bound)
            run_terrain_report(plan, out, runs, command_line(ARGV), lim)
            return
        plan = ReportPlan.make(
            self.quick,
            self.seeds,
            self.iterations,
            self.num_envs,
            self.gaits,
            self.methods,
            self.iml_factor,
            self.gait_factor,
            self.conditioned_factor,
            self.iml_seeds,
        )
        run_report(plan, out, runs, command_line(ARGV), self.quick)


Commands = (
    Annotated[Train, tyro.conf.subcommand("train")]
    | Annotated[Eval, tyro.conf.subcommand("eval")]
    | Annotated[Bench, tyro.conf.subcommand("bench")]
    | Annotated[Export, tyro.conf.subcommand("export")]
    | Annotated[Sim2sim, tyro.conf.subcommand("sim2sim")]
    | Annotated[Serve, tyro.conf.subcommand("serve")]
    | Annotated[Play, tyro.conf.subcommand("play")]
    | Annotated[Replay, tyro.conf.subcommand("replay")]
    | Annotated[Render, tyro.conf.subcommand("render")]
    | Annotated[ExportHtml, tyro.conf.subcommand("export-html")]
    | Annotated[Report, tyro.conf.subcommand("report")]
    | Annotated[Robots, tyro.conf.subcommand("robots")]
)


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


ARGV: list[str] = []
"""the arguments of the running command (a report records the command that made it)"""


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    ARGV[:] = argv
    if not argv or argv[0].startswith("--") and argv[0] not in ("--help",):
        argv = ["serve", *argv]  # `leglab` alone is the live lab
    try:
        cmd = tyro.cli(Commands, args=argv, prog="leglab")
        cmd()
    except (ValueError, CheckpointError, OSError, RuntimeError) as e:
        print(f"leglab: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("\ninterrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
