"""No fixed joint or foot counts: a toy biped with 4 joints and 2 feet, from an inline MJCF, trains a few
iterations, records, replays, renders and is drawn by the viewer, with no code of its own."""

import numpy as np
import pytest
import torch

from leglab.app.lab.replay import ReplaySource
from leglab.app.lab.session import follow_training, record_session
from leglab.app.lab.viewer import Viewer, free_port
from leglab.app.outputs.render import render_recording
from leglab.core.config import ActionCfg, EnvCfg
from leglab.core.env import VelocityEnv
from leglab.core.recording import fresh_session_path, read_recording
from leglab.policies.evaluate import EvalCommand, evaluate
from leglab.policies.ppo_cfg import PPOCfg
from leglab.policies.train import Trainer
from leglab.robots import register_robot


def test_the_toy_biped_has_its_own_counts(toy):
    # the lift's own joint pattern, without the stride the feedforward adds to it by default
    env = VelocityEnv(EnvCfg(robot="toy_biped", gait="walk", num_envs=4, action=ActionCfg(stride=0.0)))
    assert env.num_actions == 4 and env.gait_names == (
        "stand",
        "step",
        "walk",
        "level_walk",
        "march",
        "jump",
        "hop",
    )
    assert env.phase.shape == (4, 2) and env.contacts.shape == (4, 2) and env.a_ff.shape == (4, 4)
    # the walk alternates the legs, and each leg's feedforward lifts its own hip and folds its own knee
    assert np.all(env.gait_offsets[env.gait_names.index("walk")] == [0.0, 0.5])
    lifted = env.lift[:, 0] > 0
    assert np.allclose(env.a_ff[:, 1], -2 * env.a_ff[:, 0]) and np.all(env.a_ff[lifted, 0] > 0)
    with pytest.raises(ValueError, match="valid gaits: stand, step, walk, level_walk, march, jump, hop"):
        VelocityEnv(EnvCfg(robot="toy_biped", gait="trot", num_envs=2))


def test_a_toy_biped_trains_records_replays_and_renders(toy, tmp_path):
    run = tmp_path / "run"
    trainer = Trainer(
        EnvCfg(robot="toy_biped", gait="walk", num_envs=16, seed=0),
        PPOCfg(num_steps_per_env=8),
        run,
        quiet=True,
    )
    stream, recorder = record_session(trainer.env, fresh_session_path(run), 4, "toy")
    follow_training(trainer, stream, recorder)
    trainer.run(iterations=3)
    recorder.close()
    assert np.isfinite(trainer.env.sim.qpos).all()
    assert (run / "model_3.pt").exists() or any(run.glob("model_*.pt"))

    rec = read_recording(run / "session.rrd")
    assert rec.robot.name == "toy_biped" and rec.robot.num_joints == 4 and len(rec.frames) == 3 * 8
    f = rec.frames[-1]
    assert f.qpos.shape == (4, 7 + 4) and f.torques.shape == (4, 4) and f.contacts.shape == (4, 2)
    assert f.gait == ["walk"] * 4 and f.status["iteration"] == 1.0  # the last rollout follows iteration 1
    assert not np.allclose(rec.frames[0].qpos, f.qpos), "the toy moved"

    # the recording carries the model itself: it replays and renders with the robot unregistered
    from leglab.robots import ROBOTS

    ROBOTS.pop("toy_biped")
    try:
        png = render_recording(run / "session.rrd", tmp_path / "toy.png", 64, 48)
        import imageio.v3 as iio

        assert iio.imread(png).std() > 1.0
        source = ReplaySource(read_recording(run / "session.rrd"))
        viewer = Viewer(source, port=free_port())
        try:
            viewer.show(source.frames[-1])  # the scene, trails and feet of a 4-joint, 2-foot robot
            assert viewer.foot_trails[-1].shape == (4, 2, 3)
        finally:
            viewer.stop()
    finally:
        register_robot(toy)

    res = evaluate(run, EvalCommand(vx=0.2), seconds=1.5, num_envs=4)
    assert 0.0 <= res["survival"] <= 1.0 and res["command"]["vx"] == 0.2 and res["unstable_resets"] == 0


def test_a_joint_action_of_the_wrong_width_is_refused(toy):
    env = VelocityEnv(EnvCfg(robot="toy_biped", gait="walk", num_envs=2))
    with pytest.raises(ValueError, match=r"\(2, 4\)"):
        env.step(torch.zeros(2, 12))
