"""Headless rendering: a policy or a recording to MP4 or PNG with MuJoCo's offscreen renderer (EGL)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import mujoco
import numpy as np

if TYPE_CHECKING:
    from ...policies.evaluate import EvalCommand


def _camera() -> mujoco.MjvCamera:
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
    cam.trackbodyid = 1
    cam.distance, cam.elevation, cam.azimuth = 1.6, -18.0, 135.0
    return cam


def _write(out: Path, frames: list[np.ndarray], fps: float) -> Path:
    import imageio.v2 as iio2
    import imageio.v3 as iio

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    if out.suffix.lower() in (".png", ".jpg", ".jpeg"):
        iio.imwrite(out, frames[-1])
    elif out.suffix.lower() in (".mp4", ".webm"):
        # macro_block_size=1 keeps the requested size (ffmpeg would pad to multiples of 16)
        iio2.mimwrite(out, frames, fps=fps, macro_block_size=1)
    elif out.suffix.lower() == ".gif":
        iio.imwrite(out, np.stack(frames), duration=1000.0 / fps, loop=0)
    else:
        raise ValueError(f"an output file must end in .mp4, .gif, .webm or .png, got {out.name}")
    return out


def _frames_from_qpos(model: mujoco.MjModel, qpos: np.ndarray, width: int, height: int) -> list[np.ndarray]:
    data = mujoco.MjData(model)
    cam = _camera()
    out = []
    with mujoco.Renderer(model, height=height, width=width) as r:
        for q in qpos:
            data.qpos[:] = q
            mujoco.mj_forward(model, data)
            r.update_scene(data, camera=cam)
            out.append(r.render().copy())
    return out


def render_policy(
    run_dir: Path,
    out: Path,
    seconds: float,
    width: int,
    height: int,
    command: EvalCommand | None = None,
) -> Path:
    from ...policies.evaluate import EvalCommand, fixed_command_env

    command = command or EvalCommand()
    env, policy, obs = fixed_command_env(run_dir, command, num_envs=1, seconds=seconds)
    qpos = []
    still = out.suffix.lower() in (".png", ".jpg", ".jpeg")
    for _ in range(int(round(seconds / env.dt))):
        obs, _, done, _ = env.step(policy(obs))
        policy.reset(done)
        qpos.append(env.sim.qpos[0].copy())
    if still:
        qpos = qpos[-1:]
    frames = _frames_from_qpos(env.sim.model, np.array(qpos), width, height)
    return _write(out, frames, 1.0 / env.dt)


def render_recording(
    rrd: Path, out: Path, width: int, height: int, world: int = 0, seconds: float | None = None
) -> Path:
    from ...core.recording import read_recording

    rec = read_recording(rrd)
    frames = rec.frames
    if seconds is not None:
        frames = [f for f in frames if f.t - frames[0].t <= seconds]
    from ...core.sim import build_model

    model = build_model(rec.robot, grid=rec.grid)
    k = min(world, frames[0].qpos.shape[0] - 1)
    qpos = np.array([f.qpos[k] for f in frames])
    dt = np.median(np.diff([f.t for f in frames])) if len(frames) > 1 else 0.02
    if out.suffix.lower() in (".png", ".jpg", ".jpeg"):
        qpos = qpos[-1:]
    return _write(out, _frames_from_qpos(model, qpos, width, height), 1.0 / max(dt, 1e-3))
