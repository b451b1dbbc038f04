"""The frame stream: what the viewer and the recorder see of the simulation.

A `Frame` is the state of K shown worlds at one instant, plus the scalars the plots and panels need. The
stream subscribes to the env's step listeners and hands frames to sinks: a viewer takes the latest frame
at most `rate` times per second of wall clock, a recorder takes every step. Replay reads the same frames
back from a file (core.recording).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple

import mujoco
import numpy as np


@dataclass
class Frame:
    t: float
    """sim time since the stream started [s]"""
    step: int
    """env steps since the stream started"""
    worlds: np.ndarray
    """(K,) ids of the shown worlds"""
    qpos: np.ndarray
    """(K, nq) generalized positions (MuJoCo order, wxyz root quaternion)"""
    command: np.ndarray
    """(K, len(COMMANDS)) the command columns of core.commands.COMMANDS"""
    gait: list[str]
    """gait name per shown world"""
    velocity: np.ndarray
    """(K, 3) measured body-frame vx, vy [m/s] and yaw rate [rad/s]"""
    torques: np.ndarray
    """(K, joints) actuator torques [N·m]"""
    contacts: np.ndarray
    """(K, feet) foot contacts"""
    rewards: dict[str, float] = field(default_factory=dict)
    """each reward term's mean over all worlds, per second of sim"""
    latents: np.ndarray | None = None
    """(K, H) activations of the policy's last hidden layer, when a policy is attached"""
    iteration: int | None = None
    """training iteration, when training"""
    status: dict[str, float] = field(default_factory=dict)
    """the training status at this frame (iteration, steps/s, mean reward and episode length, fraction done)"""
    tiles: np.ndarray | None = None
    """(K, 2) the terrain tile (row = level, column) each shown world's episode started on; None off a grid"""


@dataclass
class Embedding:
    points: np.ndarray
    """(M, 2) embedded latents"""
    labels: list[str]
    """one label per point, in input order"""


def frame_from_env(
    env,
    worlds: np.ndarray,
    t: float,
    step: int,
    latents: np.ndarray | None,
    iteration: int | None,
    status: dict,
) -> Frame:
    c = env.command
    vel = np.concatenate([env.base_lin_vel[worlds, :2], env.base_ang_vel[worlds, 2:3]], axis=1)
    return Frame(
        t=t,
        step=step,
        worlds=worlds.copy(),
        qpos=env.sim.qpos[worlds].copy(),
        command=c.values[worlds].astype(np.float32),
        gait=[env.gait_names[i] for i in c.gait_idx[worlds]],
        velocity=vel.astype(np.float32),
        torques=env.torques[worlds].copy(),
        contacts=env.contacts[worlds].copy(),
        rewards={k: float(v.mean() / env.dt) for k, v in env.last_rewards.items()},
        latents=None if latents is None else np.asarray(latents[worlds], dtype=np.float32),
        iteration=iteration,
        status=dict(status),
        tiles=env.tiles_of(worlds),
    )


def display_offsets(num_worlds: int, spacing: float = 1.5) -> np.ndarray:
    """(K, 3) grid positions, centred on the origin, at which the shown worlds are drawn side by side.

    Every simulated world starts at its own origin; drawn as they are, K robots would overlap.
    """
    cols = int(np.ceil(np.sqrt(num_worlds)))
    i = np.arange(num_worlds)
    grid = np.stack([i % cols, i // cols, np.zeros(num_worlds)], axis=1).astype(np.float64)
    grid[:, :2] -= grid[:, :2].mean(axis=0)
    return grid * spacing


class Poses(NamedTuple):
    xpos: np.ndarray
    """(K, nbody, 3) body positions [m]"""
    xmat: np.ndarray
    """(K, nbody, 3, 3) body rotation matrices"""
    xquat: np.ndarray
    """(K, nbody, 4) body orientations, MuJoCo's wxyz"""
    sites: np.ndarray
    """(K, nsite, 3) positions of the requested sites [m]"""


class Kinematics:
    """Body and site poses from qpos, one world at a time (cheap: only K worlds, at frame rate)."""

    def __init__(
        self, model: mujoco.MjModel, site_names: tuple[str, ...] = (), offsets: np.ndarray | None = None
    ):
        """With `offsets` (K, 3), world i's poses are shifted by offsets[i] (see `display_offsets`)."""
        self.offsets = offsets
        self.model = model
        self.data = mujoco.MjData(model)
        self.sites = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, s) for s in site_names]

    def __call__(self, qpos: np.ndarray) -> Poses:
        k = qpos.shape[0]
        nb = self.model.nbody
        xpos, xmat, xquat = np.empty((k, nb, 3)), np.empty((k, nb, 3, 3)), np.empty((k, nb, 4))
        site = np.empty((k, len(self.sites), 3))
        for i in range(k):
            self.data.qpos[:] = qpos[i]
            mujoco.mj_kinematics(self.model, self.data)
            xpos[i] = self.data.xpos
            xmat[i] = self.data.xmat.reshape(nb, 3, 3)
            xquat[i] = self.data.xquat
            site[i] = self.data.site_xpos[self.sites]
        if self.offsets is not None:
            xpos[:, 1:] += self.offsets[:k, None]  # body 0 is the world itself
            site += self.offsets[:k, None]
        return Poses(xpos, xmat, xquat, site)


@dataclass
class Sink:
    push: Callable[[Frame], None]
    rate: float | None = None
    """frames per second of wall clock; None takes every step"""
    due: float = 0.0
    """wall-clock time [s] the next frame is due"""


class FrameStream:
    """Turns env steps into frames for its sinks; attach with `env.step_listeners.append(stream)`.

    `latent_source` and `status` are set by whoever wires the session (the lab, `leglab train`): the
    stream itself knows nothing of trainers or policies.
    """

    def __init__(self, worlds: np.ndarray):
        self.worlds = np.asarray(worlds, dtype=np.int64)
        self.sinks: list[Sink] = []
        self.latent_source: Callable[[], np.ndarray | None] = lambda: None
        self.status: dict[str, float] = {}
        """the latest training status, copied into every frame"""
        self.iteration: int | None = None
        self.step = 0
        self.lock = threading.Lock()

    def add_sink(self, push: Callable[[Frame], None], rate: float | None = None) -> Sink:
        s = Sink(push, rate)
        with self.lock:
            self.sinks.append(s)
        return s

    def remove_sink(self, sink: Sink) -> None:
        with self.lock:
            if sink in self.sinks:
                self.sinks.remove(sink)

    def __call__(self, env) -> None:
        self.step += 1
        now = time.perf_counter()
        frame = None
        with self.lock:
            sinks = list(self.sinks)
        for s in sinks:
            if s.rate is not None:
                if now < s.due:
                    continue
                # keep the average rate when steps arrive at a period that does not divide the frame period;
                # the first frame anchors the schedule, so a sink never starts with a catch-up burst
                period = 1.0 / s.rate
                s.due = now + period if s.due == 0.0 else max(s.due + period, now - 0.5 * period)
            if frame is None:
                frame = frame_from_env(
                    env,
                    self.worlds,
                    self.step * env.dt,
                    self.step,
                    self.latent_source(),
                    self.iteration,
                    self.status,
                )
            s.push(frame)


def shown_worlds(num_shown: int, num_envs: int) -> np.ndarray:
    """The worlds a session shows and records: the first `num_shown`."""
    return np.arange(min(num_shown, num_envs))


class LatestFrame:
    """A one-slot mailbox: the producer never waits, the consumer takes the newest frame."""

    def __init__(self):
        self._frame: Frame | None = None
        self._lock = threading.Lock()
        self.count = 0

    def __call__(self, frame: Frame) -> None:
        with self._lock:
            self._frame = frame
            self.count += 1

    def take(self) -> Frame | None:
        with self._lock:
            f, self._frame = self._frame, None
            return f
