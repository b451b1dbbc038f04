import time

import numpy as np
import pytest
import torch

from leglab.app.lab.tsne import TsneWorker, embed
from leglab.core.config import EnvCfg
from leglab.core.env import VelocityEnv
from leglab.core.frames import FrameStream, Kinematics, LatestFrame, shown_worlds


@pytest.fixture(scope="module")
def env():
    return VelocityEnv(EnvCfg(num_envs=8))


def test_every_step_sink_sees_every_step_and_throttled_sink_keeps_its_rate(env):
    stream = FrameStream(shown_worlds(4, env.num_envs))
    every, slow = [], []
    stream.add_sink(every.append)
    stream.add_sink(slow.append, rate=20.0)
    env.step_listeners.append(stream)
    try:
        t0 = time.perf_counter()
        while time.perf_counter() - t0 < 1.0:
            env.step(torch.zeros(8, 12))
            time.sleep(0.004)
        elapsed = time.perf_counter() - t0
    finally:
        env.step_listeners.remove(stream)
    assert len(every) == stream.step
    assert len(slow) <= 20 * elapsed + 2
    assert len(slow) >= 0.7 * 20 * elapsed
    f = every[-1]
    assert f.qpos.shape == (4, env.sim.model.nq) and f.command.shape == (4, 5) and f.velocity.shape == (4, 3)
    assert set(f.rewards) == {t.name for t in env.reward_terms}


def test_frame_is_a_copy_not_a_view(env):
    stream = FrameStream(shown_worlds(2, env.num_envs))
    got = []
    stream.add_sink(got.append)
    env.step_listeners.append(stream)
    env.step(torch.zeros(8, 12))
    env.step_listeners.remove(stream)
    before = got[0].qpos.copy()
    env.step(torch.zeros(8, 12))
    assert np.array_equal(got[0].qpos, before)


def test_latest_frame_keeps_only_the_newest():
    box = LatestFrame()
    box("a")
    box("b")
    assert box.take() == "b" and box.take() is None


def test_kinematics_places_the_trunk_at_qpos(env):
    kin = Kinematics(env.sim.model, env.robot.foot_sites)
    env.reset_now(np.arange(env.num_envs))  # standing, feet under the trunk (earlier tests stepped it)
    q = env.sim.qpos[:3].copy()
    xpos, _, _, feet = kin(q)
    assert np.allclose(xpos[:, 1], q[:, :3])
    assert feet.shape == (3, 4, 3) and np.all(feet[:, :, 2] < q[:, None, 2])


def test_tsne_maps_latents_to_2d_points_and_keeps_labels():
    rng = np.random.default_rng(0)
    a = rng.normal(0, 0.1, (30, 16)) + 3.0
    b = rng.normal(0, 0.1, (30, 16)) - 3.0
    labels = ["fast"] * 30 + ["slow"] * 30
    emb = embed(np.concatenate([a, b]), labels)
    assert emb.points.shape == (60, 2) and emb.labels == labels
    ca, cb = emb.points[:30].mean(0), emb.points[30:].mean(0)
    spread = max(emb.points[:30].std(0).max(), emb.points[30:].std(0).max())
    assert np.linalg.norm(ca - cb) > 3 * spread, "two separated clusters stay separated"


def test_tsne_worker_runs_in_the_background_and_reports():
    done = []
    w = TsneWorker(done.append)
    rng = np.random.default_rng(1)
    w.add(rng.normal(size=(40, 8)), ["x"] * 20 + ["y"] * 20)
    assert w.request()
    assert not w.request(), "a second request while one runs is refused"
    deadline = time.time() + 60
    while not done and time.time() < deadline:
        time.sleep(0.05)
    assert done and done[0].points.shape == (40, 2) and done[0].labels[:1] == ["x"]


def test_tsne_rejects_mismatched_labels():
    with pytest.raises(ValueError, match="one label each"):
        embed(np.zeros((10, 4)), ["a"] * 3)
