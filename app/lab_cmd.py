"""`leglab serve`, `play`, `replay`, `render` and `export-html`: the browser lab and its recordings."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated

import tyro

from ..policies.evaluate import EvalCommand
from .train_cmd import Task, override_robot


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
    stream_in_thread: bool = False
    """run the pages' stream in a thread of the lab's process instead of a process of its own (whose Python
    work then shares the training's GIL)"""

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
            self.ppo_cfg(cfg),
            self.stream_cpu,
            not self.stream_in_thread,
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
