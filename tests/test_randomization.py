"""Domain randomization: per-world draws in their ranges that change what the sim does."""

import numpy as np
import pytest
import torch

from leglab.core.config import ActionCfg, EnvCfg
from leglab.core.env import VelocityEnv
from leglab.core.randomization import REFERENCE_MASS_KG, DRCfg, damping_ratio

OFF = dict(
    friction=None,
    restitution=None,
    base_mass_kg=None,
    com_offset_m=None,
    link_mass_scale=None,
    kp_scale=None,
    kd_scale=None,
    delay_s=None,
    push_interval_s=None,
    noise_gyro=0.0,
    noise_joint_pos=0.0,
    noise_joint_vel=0.0,
)


def env_with(n: int = 8, seed: int = 0, **dr) -> VelocityEnv:
    cfg = EnvCfg(num_envs=n, seed=seed, action=ActionCfg(kind="joint"), dr=DRCfg(enabled=True, **(OFF | dr)))
    env = VelocityEnv(cfg)
    env.command.hold({"vx": 0.0, "vy": 0.0, "yaw": 0.0})
    return env


def test_every_draw_lies_in_its_range_per_world_and_reaches_the_batch():
    env = VelocityEnv(EnvCfg(num_envs=64, dr=DRCfg(enabled=True)))
    dr, c = env.dr, env.cfg.dr
    assert np.all((env.friction >= 0.1) & (env.friction <= 1.5)) and env.friction.std() > 0.2
    scale = dr.mass_scale
    assert scale == pytest.approx(15.017 / REFERENCE_MASS_KG, rel=1e-3)
    assert np.all((dr.added_mass >= -2 * scale - 1e-6) & (dr.added_mass <= 5 * scale + 1e-6))
    assert np.all((dr.restitution >= 0) & (dr.restitution <= 0.25))
    for name in ("link_scale", "kp_scale", "kd_scale"):
        lo, hi = getattr(c, {"link_scale": "link_mass_scale"}.get(name, name))
        v = getattr(dr, name)
        assert np.all((v >= lo) & (v <= hi)) and len(np.unique(v[:, 0])) > 32, name
    assert np.all((dr.delay >= 0) & (dr.delay <= 0.040 + 1e-9))
    # the batch's own per-world fields hold them
    m = env.sim.model
    np.testing.assert_allclose(dr.gainprm[:, :, 0], m.actuator_gainprm[:, 0] * dr.kp_scale, rtol=1e-6)
    np.testing.assert_allclose(dr.body_mass[:, dr.trunk], m.body_mass[dr.trunk] + dr.added_mass, rtol=1e-5)
    feet = env._foot_geom_ids
    np.testing.assert_allclose(
        env._friction_field[:, feet, 0], np.repeat(env.friction[:, None], 4, 1), rtol=1e-6
    )
    # the critic sees every drawn value; the actor does not
    obs = env.get_observations()
    assert obs["critic"].shape[1] == obs["actor"].shape[1] + env.privileged_obs.dim
    assert "dr_params" in env.privileged_obs.slices


def test_a_reset_draws_new_values_for_that_world_only():
    env = VelocityEnv(EnvCfg(num_envs=4, dr=DRCfg(enabled=True)))
    before = env.dr.kp_scale.copy(), env.friction.copy()
    env.reset_now(np.array([2]))
    changed = np.any(env.dr.kp_scale != before[0], axis=1)
    assert changed.tolist() == [False, False, True, False] and env.friction[2] != before[1][2]


def stance_height(env: VelocityEnv, steps: int = 75) -> np.ndarray:
    hs = []
    for _ in range(steps):
        env.step(torch.zeros(env.num_envs, 12))
        hs.append(env.height.copy())
    return np.mean(hs[-25:], axis=0)


def test_a_heavier_base_sinks_the_stance():
    light = stance_height(env_with(base_mass_kg=(-2.0, -2.0)))
    heavy = stance_height(env_with(base_mass_kg=(5.0, 5.0)))
    assert np.all(heavy < light - 0.005)


def same_start(delays: list[float]) -> VelocityEnv:
    """Worlds in one state, standing on zero actions, delayed by `delays` [s]."""
    env = env_with(n=len(delays), delay_s=(0.0, 0.040))
    env.dr.delay[:] = delays
    for _ in range(10):
        env.step(torch.zeros(len(delays), 12))
    ids = np.arange(len(delays))
    env.sim.set_state(ids, np.tile(env.sim.qpos[0], (len(ids), 1)), np.tile(env.sim.qvel[0], (len(ids), 1)))
    return env


def test_a_delay_shifts_the_torque_response_by_whole_steps_and_substeps():
    # 0, 1 and 2 control steps (20 ms each); 1 step and one 5 ms substep
    env = same_start([0.0, 0.020, 0.040, 0.025])
    base = env.sim.actuator_force[:, 1].copy()
    u = torch.zeros(4, 12)
    u[:, 1] = 1.0  # a thigh target step of 0.25 rad
    jumped = []
    for _ in range(3):
        env.step(u)
        jumped.append(np.abs(env.sim.actuator_force[:, 1] - base) > 5.0)
    first = [int(np.argmax([j[w] for j in jumped])) for w in range(4)]
    assert first == [0, 1, 2, 1]


def test_the_delay_remainder_holds_the_old_target_for_its_substeps():
    env = same_start([0.0, 0.020, 0.025, 0.035])
    old, new = np.zeros((4, 12), np.float32), np.ones((4, 12), np.float32)
    env.dr.history[:] = old
    env.dr.substep_targets(new)  # this step's target changes to `new`
    at = env.dr.substep_targets(new)  # one step later
    applied = np.array([[at(s)[w, 0] for s in range(4)] for w in range(4)])
    # 20 ms: a whole step back, all new by now; 25 ms: one substep of the old; 35 ms: three
    assert applied.tolist() == [[1, 1, 1, 1], [1, 1, 1, 1], [0, 1, 1, 1], [0, 0, 0, 1]]


def test_pushes_come_on_schedule_and_move_the_trunk():
    env = env_with(n=16, push_interval_s=0.2, push_vel=0.4)
    for _ in range(9):
        env.step(torch.zeros(16, 12))
    assert np.all(env.dr.push == 0)
    env.step(torch.zeros(16, 12))  # 0.2 s
    assert np.all(np.abs(env.dr.push) <= 0.4) and np.abs(env.dr.push).max() > 0.2


def test_sensor_noise_reaches_the_actor_only():
    env = env_with(n=8, noise_joint_pos=0.01, noise_gyro=0.2)
    obs = env.get_observations()
    a, c = obs["actor"].numpy(), obs["critic"].numpy()
    jp, gy = env.obs_slice("joint_pos"), env.obs_slice("base_ang_vel")
    d = np.abs(a[:, jp] - c[:, jp])
    assert 0 < d.max() <= 0.01 + 1e-6
    assert 0 < np.abs(a[:, gy] - c[:, gy]).max() <= 0.2 * 0.25 + 1e-6
    vel = env.obs_slice("velocity_command")
    assert np.array_equal(a[:, vel], c[:, vel])


def test_restitution_maps_to_a_bouncier_contact():
    assert damping_ratio(np.array([0.0]))[0] == 1.0
    z = damping_ratio(np.array([0.05, 0.25]))
    assert 1.0 > z[0] > z[1] > 0.3


def test_bad_ranges_are_clear_errors():
    with pytest.raises(ValueError, match="dr.kp_scale"):
        EnvCfg(dr=DRCfg(enabled=True, kp_scale=(1.2, 0.8))).validate()
    with pytest.raises(ValueError, match="dr.restitution"):
        EnvCfg(dr=DRCfg(enabled=True, restitution=(0.0, 1.5))).validate()
