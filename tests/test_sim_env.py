import dataclasses

import mujoco
import numpy as np
import pytest
import torch

from leglab.core import rewards
from leglab.core.config import ActionCfg, EnvCfg
from leglab.core.env import VelocityEnv
from leglab.core.gaits import GAIT_NAMES
from leglab.core.sim import BatchSim
from leglab.core.state import TaskState
from leglab.robots import get_robot


def test_batch_sim_resets_one_world_and_counts_nan(tiny_mjcf):
    model = mujoco.MjSpec.from_string(tiny_mjcf).compile()
    sim = BatchSim(get_robot("quadruped"), 4, decimation=4, model=model)
    sim.step()
    sim.qvel[2, 0] = np.nan
    bad = sim.step()
    assert list(bad) == [2] and sim.unstable_resets == 1
    before = sim.qpos[0].copy()
    sim.set_state(np.array([2]), sim.qpos0, np.zeros(model.nv))
    assert np.allclose(sim.qpos[2], sim.qpos0) and np.allclose(sim.qpos[0], before)


def test_malformed_mjcf_gets_a_clear_error(tmp_path):
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body><geom type='sphere'/></body></worldbody")
    robot = dataclasses.replace(get_robot("quadruped"), mjcf=bad)
    with pytest.raises(ValueError, match="cannot load MJCF .*bad.xml"):
        robot.load_model()


def test_unknown_robot_lists_valid_ones():
    with pytest.raises(ValueError, match="valid robots: bennett, biped, quadruped"):
        get_robot("go3")


def test_quadruped_matches_go2_figures():
    m = get_robot("quadruped").load_model()
    assert 14.0 < m.body_mass.sum() < 16.0
    assert m.nu == 12
    calf = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "FL_calf")
    assert np.isclose(np.linalg.norm(m.body_pos[calf]), 0.213)
    assert np.allclose(m.actuator_forcerange[:3, 1], [23.7, 23.7, 45.43])


def small_env(**kw) -> VelocityEnv:
    return VelocityEnv(EnvCfg(num_envs=kw.pop("num_envs", 8), **kw))


def test_instruction_action_is_bounded_around_the_feedforward():
    env = small_env()
    u = torch.randn(8, 12) * 100
    env.step(u)
    target = env.joint_targets(u.numpy())
    a = target - env.q0
    inside = (target > env.q_low + 1e-6) & (target < env.q_high - 1e-6)
    assert np.all(np.abs(a - env.a_ff)[inside] <= env.cfg.action.bound + 1e-6)
    assert np.abs(a - env.a_ff).max() > 0.9 * env.cfg.action.bound


def test_joint_action_is_q0_plus_scaled_u():
    env = small_env(action=ActionCfg(kind="joint"))
    u = np.full((8, 12), 0.4, np.float32)
    assert np.allclose(env.joint_targets(u), np.clip(env.q0 + 0.25 * 0.4, env.q_low, env.q_high))


def test_robot_stands_for_five_seconds_under_zero_command():
    env = small_env(gait="stand", action=ActionCfg(kind="joint"))
    env.command.hold({"vx": 0.0, "vy": 0.0, "yaw": 0.0})
    falls = 0
    for _ in range(int(5.0 / env.dt)):
        env.step(torch.zeros(8, 12))
        falls += int(env.terminated.sum())
    assert falls == 0
    assert np.all(env.height > 0.2)
    assert np.all(np.abs(env.base_lin_vel[:, :2]) < 0.1)


def test_wrong_action_shape_is_rejected():
    env = small_env()
    with pytest.raises(ValueError, match="actions must have shape"):
        env.step(torch.zeros(8, 3))


def test_nan_world_resets_is_counted_and_training_goes_on():
    env = small_env()
    env.sim.qvel[3, :] = np.nan
    obs, rew, done, extras = env.step(torch.zeros(8, 12))
    assert bool(done[3]) and env.unstable_count == 1
    assert torch.isfinite(obs["actor"]).all() and torch.isfinite(rew).all()
    assert extras["episode"]["Episode_Termination/unstable"] == 1
    env.step(torch.zeros(8, 12))


def test_a_term_that_gives_nan_is_named_not_passed_to_training():
    env = small_env()
    # a corrupt per-world parameter the critic reads, in a world whose physics is sound
    env.friction[2] = np.nan
    with pytest.raises(ValueError, match=r"observation terms \['friction'\] .* worlds \[2\]"):
        env.step(torch.zeros(8, 12))
    env = small_env()
    t = env.reward_terms[0]
    env.reward_terms[0] = t._replace(fn=lambda s, **k: np.where(np.arange(8) == 5, np.nan, 0.0))
    with pytest.raises(ValueError, match=rf"reward terms \['{t.name}'\]"):
        env.step(torch.zeros(8, 12))


def test_observation_groups_and_time_outs():
    env = small_env(episode_s=0.1)
    obs = env.get_observations()
    assert obs["critic"].shape[1] > obs["actor"].shape[1]
    assert torch.equal(obs["critic"][:, : obs["actor"].shape[1]], obs["actor"])
    seen = False
    for _ in range(6):
        _, _, done, extras = env.step(torch.zeros(8, 12))
        seen |= bool(extras["time_outs"].any())
    assert seen


def state(**kw):
    """The task state the reward terms read: built by hand, no env needed."""
    return TaskState.blank(2, **kw)


def test_tracking_rewards_peak_at_the_command():
    cmd = np.array([[0.5, 0.0, 0.3]] * 2, np.float32)
    on = state(cmd=cmd, base_lin_vel=np.array([[0.5, 0, 0]] * 2), base_ang_vel=np.array([[0, 0, 0.3]] * 2))
    off = state(cmd=cmd, base_lin_vel=np.array([[0.0, 0, 0]] * 2), base_ang_vel=np.array([[0, 0, 0.0]] * 2))
    for term in (rewards.track_lin_vel_xy_exp, rewards.track_ang_vel_z_exp):
        assert np.allclose(term(on), 1.0) and np.all(term(off) < 1.0) and term(on).shape == (2,)


def test_penalties_are_zero_at_rest_and_grow_with_the_fault():
    calm = state()
    faulty = state(
        base_lin_vel=np.array([[0, 0, 1.0]] * 2),
        base_ang_vel=np.array([[1.0, 1.0, 0]] * 2),
        projected_gravity=np.tile([0.5, 0, -0.86], (2, 1)),
        feedback=np.ones((2, 12)),
        torques=np.ones((2, 12)),
        dq=np.ones((2, 12)),
        undesired_contacts=np.ones((2, 4), bool),
    )
    for name in (
        "lin_vel_z_l2",
        "ang_vel_xy_l2",
        "flat_orientation_l2",
        "action_rate_l2",
        "torques_l2",
        "dof_acc_l2",
        "collision",
    ):
        fn = rewards.get_term(name)
        assert np.allclose(fn(calm), 0.0), name
        assert np.all(fn(faulty) > 0.0), name
        assert EnvCfg().rewards.weights[name] < 0, f"{name} must be a penalty"


def test_feet_air_time_rewards_long_steps_only_when_moving():
    long_step = dict(last_air_time=np.full((2, 4), 0.8), first_contact=np.ones((2, 4), bool))
    moving = state(cmd=np.array([[0.5, 0, 0]] * 2, np.float32), **long_step)
    standing = state(**long_step)
    assert np.all(rewards.feet_air_time(moving) > 0) and np.allclose(rewards.feet_air_time(standing), 0)
    short = state(
        cmd=np.array([[0.5, 0, 0]] * 2, np.float32),
        last_air_time=np.full((2, 4), 0.2),
        first_contact=np.ones((2, 4), bool),
    )
    assert np.all(rewards.feet_air_time(short) < 0)


def test_gait_contact_counts_matching_feet():
    s = state(
        contacts=np.array([[1, 1, 0, 0], [1, 0, 1, 0]], bool),
        desired_contacts=np.array([[1, 1, 0, 0], [0, 1, 0, 1]], bool),
    )
    assert np.allclose(rewards.gait_contact(s), [1.0, 0.0])


def test_shaped_contact_terms_measure_distance_from_the_schedule():
    want = np.array([[1, 1, 0, 0]] * 2, bool)
    s = state(foot_force=np.array([[40.0, 40, 0, 0], [40, 40, 40, 40]]), desired_contacts=want)
    # only the swing feet that push count, each by how hard
    assert np.allclose(rewards.swing_foot_force(s), [0.0, 2.0], atol=1e-6)
    assert np.allclose(rewards.stance_foot_speed(s), 0.0)
    s.foot_vel[1, :, 0] = 1.0  # every foot slides at 1 m/s: only the two stance feet are penalised
    assert rewards.stance_foot_speed(s)[0] == 0.0 and 1.9 < rewards.stance_foot_speed(s)[1] < 2.0


def test_foot_velocity_has_no_spike_at_a_reset():
    env = VelocityEnv(EnvCfg(num_envs=2, gait="stand"))
    for _ in range(5):
        env.step(torch.zeros(2, 12))
    assert np.abs(env.foot_vel).max() < 1.0  # standing
    env.reset_worlds(np.array([0]))  # the robot jumps back to its spawn; that is no foot motion
    env.step(torch.zeros(2, 12))
    assert np.abs(env.foot_vel).max() < 1.0


def test_unstable_gaits_train_with_a_stronger_contact_reward():
    cfg = EnvCfg()
    assert cfg.rewards.for_gait("trot")["gait_contact"] == 0.5
    assert cfg.rewards.for_gait("pace")["gait_contact"] == 2.0
    pace = VelocityEnv(EnvCfg(num_envs=2, gait="pace"))
    weights = {t.name: t.weights for t in pace.reward_terms}
    g = GAIT_NAMES.index
    assert weights["gait_contact"][g("pace")] == pytest.approx(2.0 * pace.dt)
    assert weights["gait_contact"][g("trot")] == pytest.approx(0.5 * pace.dt)
    from leglab.policies.methods import configure

    mimic = configure("mimic", EnvCfg(gait="pace"))
    assert "gait_contact" not in mimic.rewards.for_gait("pace")


def test_a_gait_conditioned_task_draws_each_world_a_gait_and_rewards_it_by_that_gait():
    cfg = EnvCfg(num_envs=64, gait="trot")
    cfg.commands.gaits = ("trot", "pace", "bound")
    env = VelocityEnv(cfg)
    drawn = {GAIT_NAMES[i] for i in env.command.gait_idx}
    assert drawn == {"trot", "pace", "bound"}
    env.command.apply(np.array([0]), "gait", "pronk")  # a user's choice is held through resamples
    env.command.sample(np.arange(64))
    assert GAIT_NAMES[env.command.gait_idx[0]] == "pronk"
    env.step(torch.zeros(64, 12))
    trot, pace = (
        env.command.gait_idx == GAIT_NAMES.index("trot"),
        env.command.gait_idx == GAIT_NAMES.index("pace"),
    )
    # the contact reward per matching foot is 4× larger on a pace world than on a trot world
    some = rewards.gait_contact(env.state) > 0
    per_match = env.last_rewards["gait_contact"][some] / rewards.gait_contact(env.state)[some]
    trot, pace = trot[some], pace[some]
    assert trot.any() and pace.any()
    assert np.allclose(per_match[pace], 4 * per_match[trot][0], rtol=1e-4)
    with pytest.raises(ValueError, match="valid gaits"):
        bad = EnvCfg(num_envs=2)
        bad.commands.gaits = ("trot", "gallop")
        VelocityEnv(bad)


def test_each_gait_cycles_at_its_own_period_and_old_runs_keep_theirs():
    env = VelocityEnv(EnvCfg(num_envs=2, gait="trot"))
    env.command.apply(np.array([1]), "gait", "step")
    env.command.apply(np.array([0, 1]), "period", 1.2)
    assert env.period == pytest.approx([0.5 * 1.2, 0.8 * 1.2])  # step's nominal period is 0.8 s
    c0 = env.clock.copy()
    for _ in range(10):
        env.step(torch.zeros(2, 12))
    cycles = np.mod(env.clock - c0, 1.0)
    assert cycles == pytest.approx(10 * env.dt / env.period, abs=1e-4)
    old = EnvCfg().to_dict()
    del old["action"]["gait_periods"]  # a run saved before the field: every gait at `period`
    assert EnvCfg.from_dict(old).action.period_for("step") == 0.5
    bad = EnvCfg(num_envs=2)
    bad.action.gait_periods = {"step": 0.0}
    with pytest.raises(ValueError, match="positive"):
        VelocityEnv(bad)
