"""A session's wiring outside the page: the frame stream of the shown worlds, its recorder, and the
training's progress on both (the lab, `leglab train --record` and the bench share it)."""

from __future__ import annotations

from pathlib import Path

from ...core.env import VelocityEnv
from ...core.frames import FrameStream, shown_worlds
from ...core.recording import Recorder
from ...policies.train import IterationStats, Trainer

SHOWN_WORLDS = 16
"""worlds a page shows and a session records, unless told otherwise"""
TRAIN_RECORD_HZ = 10.0
"""frames per simulated second a training session records by default (play sessions record every step):
at every step, 16 worlds took about 31 KB per env step (149 MB for 200 iterations)"""
RECORD_MAX_GB = 2.0
"""default cap on one session's recording on disk [GB]"""


def record_session(
    env: VelocityEnv,
    path: Path | None,
    num_shown: int,
    config_text: str,
    rate_hz: float | None = None,
    max_gb: float | None = None,
) -> tuple[FrameStream, Recorder | None]:
    """A frame stream of the first `num_shown` worlds on `env`, and a recorder of it at `path` (if given),
    keeping `rate_hz` frames per simulated second (None: every step) and at most `max_gb` on disk."""
    stream = FrameStream(shown_worlds(num_shown, env.num_envs))
    env.step_listeners.append(stream)
    recorder = None
    if path is not None:
        recorder = Recorder(
            path,
            env.sim.model,
            env.robot,
            stream.worlds,
            env.gait_names,
            config_text,
            rate_hz=rate_hz,
            max_bytes=None if max_gb is None else max_gb * 1e9,
            terrain=env.terrain_spec(),
            grid=env.grid,
        )
        stream.add_sink(recorder)
    return stream, recorder


def follow_training(trainer: Trainer, stream: FrameStream, recorder: Recorder | None) -> None:
    """After each iteration, the stream's frames carry the new status and the recorder logs its metrics."""

    def on_iteration(s: IterationStats) -> None:
        stream.iteration = s.iteration
        stream.status = s.as_status()
        if recorder is not None:
            recorder.log_iteration(
                s.iteration,
                {
                    "mean_reward": s.mean_reward,
                    "mean_episode_length": s.mean_episode_length,
                    "steps_per_s": s.steps_per_s,
                },
            )

    trainer.listeners.append(on_iteration)
    stream.latent_source = lambda: trainer.latents.latest
