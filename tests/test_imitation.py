import numpy as np
import pytest
import torch

from leglab.core import imitation
from leglab.core.config import EnvCfg
from leglab.core.env import VelocityEnv
from leglab.core.state import TaskState
from leglab.policies.bc import BehaviourCloning
from leglab.policies.methods import CurriculumCfg, configure
from leglab.policies.policy import build_actor
from leglab.policies.ppo_cfg import PPOCfg


@pytest.fixture(params=[0.0, 1.0], ids=["no-stride", "stride"])
def mimic_env(request):
    cfg = EnvCfg(num_envs=8, seed=3)
    cfg.action.stride = request.param
    return VelocityEnv(configure("mimic", cfg))


def _pose_at_reference(env: VelocityEnv) -> None:
    qpos = env.sim.qpos.copy()
    qpos[:, 7:] = env.q0 + env.a_ff
    env.sim.set_state(np.arange(env.num_envs), qpos, np.zeros_like(env.sim.qvel))
    env._read_state()


def test_mimic_pose_and_feet_terms_peak_on_the_reference(mimic_env):
    env = mimic_env
    env.clock[:] = np.linspace(0, 1, 8, endpoint=False)  # legs at every stage of swing and stance
    env._compute_phase()
    _pose_at_reference(env)
    assert env.lift.max() > 0.1  # some feet are up
    # the stride's joint offsets follow its straight foot path to first order (the Jacobian at the default
    # pose): at the ends of a long stride, on a lifted leg, the foot is up to 4 cm off it
    tol = 2e-3 if env.stride_feet is None else 0.04
    assert env.stride_feet is None or np.abs(env.stride_feet).max() > 0.02
    np.testing.assert_allclose(env.state.feet_trunk, env.state.ref_feet_trunk, atol=tol)
    assert imitation.mimic_joint_pos(env.state) == pytest.approx(np.ones(8), abs=1e-5)
    assert imitation.mimic_end_effector(env.state).min() > (0.99 if env.stride_feet is None else 0.8)
    # off the reference, both fall
    qpos = env.sim.qpos.copy()
    qpos[:, 8::3] += 0.3
    env.sim.set_state(np.arange(8), qpos, np.zeros_like(env.sim.qvel))
    env._read_state()
    assert imitation.mimic_joint_pos(env.state).max() < 0.5
    assert imitation.mimic_end_effector(env.state).max() < 0.95


def test_mimic_starts_on_the_reference_and_ends_when_it_strays(mimic_env):
    """DeepMimic's two devices: a reset world starts in the reference pose moving at the command, and an
    episode ends when the joints stray 0.5 rad (RMS) from the reference."""
    env = mimic_env
    assert env.cfg.reference_start and env.cfg.reference_termination == imitation.MIMIC_TERMINATION_RAD
    env.sim.qpos[0, 2] = 0.05  # world 0 has fallen: it resets in this step
    env.step(torch.zeros(8, env.num_actions))
    assert env.terminated[0] and env.episode_length_buf[0] == 0
    np.testing.assert_allclose(env.q[0], np.clip(env.q0 + env.a_ff[0], env.q_low, env.q_high), atol=1e-5)
    c, yaw = env.cmd[0], env.heading_target[0]
    want = [c[0] * np.cos(yaw) - c[1] * np.sin(yaw), c[0] * np.sin(yaw) + c[1] * np.cos(yaw)]
    np.testing.assert_allclose(env.world_lin_vel[0, :2], want, atol=1e-5)
    # one world pushed ~0.9 rad (RMS) off the reference ends; the others, on it, go on
    qpos = env.sim.qpos.copy()
    qpos[:, 7:] = env.q0 + env.a_ff
    qpos[1, 7:] += np.tile([0.9, 0.9, -0.8], 4)
    env.sim.set_state(np.arange(8), qpos, np.zeros_like(env.sim.qvel))
    env.sim.ctrl[:] = qpos[:, 7:]
    env.step(torch.zeros(8, env.num_actions))
    assert env.terminated[1] and not env.terminated[2:].any()


def test_mimic_root_velocity_is_the_command(mimic_env):
    cmd = np.tile([0.5, 0.0, 0.0], (8, 1)).astype(np.float32)
    v = np.tile([0.5, 0.0, 0.0], (8, 1)).astype(np.float32)
    s = TaskState.blank(8, cmd=cmd, base_lin_vel=v)
    assert imitation.mimic_root_vel(s) == pytest.approx(np.ones(8))
    s.base_lin_vel[:, 0] = 0.0
    assert imitation.mimic_root_vel(s) == pytest.approx(np.exp(-2 * 0.25) * np.ones(8), rel=1e-5)


def test_bc_curriculum_direction_terms():
    yaw = np.array([0.3, -1.0, 2.0, 3.0], np.float32)
    s = TaskState.blank(4, yaw=yaw, heading_target=yaw.copy())
    assert imitation.look_direction(s) == pytest.approx(np.ones(4), abs=1e-5)
    s.heading_target = yaw + np.pi
    assert imitation.look_direction(s) == pytest.approx(np.zeros(4), abs=1e-5)
    s.heading_target = yaw.copy()
    s.cmd = np.tile([0.5, 0.0, 0.0], (4, 1)).astype(np.float32)
    c, si = np.cos(yaw), np.sin(yaw)
    s.world_lin_vel = np.stack([c, si, 0 * c], axis=1).astype(np.float32) * 0.5  # walking straight ahead
    assert imitation.walk_direction(s) == pytest.approx(np.ones(4), abs=1e-5)
    s.world_lin_vel *= -1  # walking backwards
    assert imitation.walk_direction(s) == pytest.approx(np.zeros(4), abs=1e-5)


def _demo(env: VelocityEnv, obs):
    robot = env.robot
    return imitation.oscillator_demo(
        obs,
        env.obs_slice("phase_cos"),
        robot.swing_joints,
        robot.num_joints,
        amplitude=0.25,
        joint_scale=0.25,
    )


def test_demonstration_moves_only_the_thighs_as_a_cosine():
    env = VelocityEnv(configure("bc_curriculum", EnvCfg(num_envs=6, seed=0)))
    obs = env.get_observations()["actor"]
    u = _demo(env, obs)
    cos = np.cos(2 * np.pi * env.phase)
    np.testing.assert_allclose(u[:, 1::3].numpy(), cos, atol=1e-5)
    assert torch.all(u[:, 0::3] == 0) and torch.all(u[:, 2::3] == 0)


def test_bc_loss_falls_on_a_fixed_demonstration():
    env = VelocityEnv(configure("bc_curriculum", EnvCfg(num_envs=64, seed=0)))
    batches = []
    for _ in range(8):  # a fixed set of observations across the gait cycle
        obs, *_ = env.step(torch.randn(64, 12) * 0.3)
        batches.append(obs.clone())
    obs = torch.cat(batches)
    torch.manual_seed(0)
    actor = build_actor(obs, PPOCfg(), 12)
    actor.update_normalization(obs)
    bc = BehaviourCloning(lambda o: _demo(env, o), strength=0.5)
    opt = torch.optim.Adam(actor.parameters(), lr=1e-3)
    first = bc.loss(actor, obs).item()
    for _ in range(150):
        loss = bc.loss(actor, obs)
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert loss.item() < 0.2 * first


def test_curriculum_boundaries_scale_the_seed_steps():
    cfg = CurriculumCfg(scale=0.1)
    assert cfg.boundaries() == [0, 1_000_000, 3_500_000]
    assert [cfg.stage_at(s) for s in (0, 999_999, 1_000_000, 3_499_999, 3_500_000, 10**9)] == [
        0,
        0,
        1,
        1,
        2,
        2,
    ]


@pytest.mark.slow
def test_curriculum_switches_stages_at_the_configured_steps(tmp_path):
    from leglab.policies.train import Trainer

    n = 32
    per_it = 24 * n
    # stage 2 after 2 iterations, stage 3 after 2 + 5 (the seed's 10 M : 25 M : 30 M)
    cur = CurriculumCfg(scale=2 * per_it / 10e6)
    assert cur.boundaries() == [0, 2 * per_it, 7 * per_it]
    tr = Trainer(
        EnvCfg(num_envs=n, seed=0),
        PPOCfg(),
        tmp_path,
        quiet=True,
        method="bc_curriculum",
        curriculum=cur,
    )
    assert tr.env.cfg.rewards.scale == 0.1 and tr.runner.alg.symmetry is tr.curriculum.bc
    assert tr.env.cfg.action.kind == "joint" and np.all(tr.env.cmd[:, 0] == 0.5)
    tr.run(iterations=9)
    rows = np.genfromtxt(tmp_path / "progress.csv", delimiter=",", names=True)
    assert list(rows["stage"].astype(int)) == [1, 1, 2, 2, 2, 2, 2, 3, 3]
    assert np.all(np.isfinite(rows["bc_loss"][:2])) and np.all(np.isnan(rows["bc_loss"][2:]))
    assert tr.curriculum.history == [(0, 0), (2 * per_it, 1), (7 * per_it, 2)]
    assert tr.env.cfg.terrain == "rough" and tr.env.terrain.rough
    assert tr.runner.alg.symmetry is None and tr.env.cfg.rewards.scale == 1.0
