"""The stride the instruction carries: its profile, its leg kinematics, and a robot it walks forward."""

import mujoco
import numpy as np
import torch

from leglab.core.config import EnvCfg
from leglab.core.env import VelocityEnv
from leglab.core.stride import StrideMap, stride_profile
from leglab.robots import get_robot

HOLD = {"vx": 0.5, "vy": 0.0, "yaw": 0.0, "period_scale": 1.0, "amplitude_scale": 1.0}


def test_the_profile_sweeps_back_through_stance_and_returns_through_swing_without_a_jump():
    phase = np.linspace(0, 1, 2001, dtype=np.float32)[None, :]
    for duty in (0.5, 0.75):
        p = stride_profile(phase, np.array([duty]))[0]
        assert p[0] == 0.5 and abs(p[-1] - 0.5) < 1e-6  # a cycle ends where it began
        i = int(duty * 2000)
        assert abs(p[i - 1] + 0.5) < 2e-3  # the end of stance is the back of the stride
        assert np.all(np.diff(p[:i]) < 0) and np.all(np.diff(p[i:]) >= 0)
        assert np.max(np.abs(np.diff(p))) < 0.01  # continuous at both switches
    assert not stride_profile(phase, np.array([1.0])).any()  # standing has no stride


def test_the_joint_offsets_move_each_foot_by_the_asked_amount():
    robot = get_robot("quadruped")
    model = robot.load_model()
    sites = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, s) for s in robot.foot_sites]
    qpos0 = model.key_qpos[0].copy()
    m = StrideMap(model, robot, qpos0, sites)
    d = mujoco.MjData(model)

    def feet(dq):
        d.qpos[:] = qpos0
        d.qpos[3:7] = (1, 0, 0, 0)
        d.qpos[7:] = np.asarray(robot.default_pose) + dq
        mujoco.mj_kinematics(model, d)
        return d.site_xpos[sites] - d.xpos[model.jnt_bodyid[0]]

    base = feet(0.0)
    for leg in range(robot.num_feet):
        for axis in (0, 1):
            move = np.zeros(2 * robot.num_feet)
            move[axis * robot.num_feet + leg] = 0.01
            delta = feet(move @ m.joints) - base
            want = np.zeros_like(delta)
            want[leg, axis] = 0.01
            assert np.allclose(delta, want, atol=1e-3), (leg, axis, delta)


def vx_with_zero_feedback(stride: float) -> float:
    cfg = EnvCfg(num_envs=16, seed=1)
    cfg.action.stride = stride
    env = VelocityEnv(cfg)
    env.command.hold(HOLD, "trot")
    env.reset_now(np.arange(16))
    vx = []
    for t in range(300):
        env.step(torch.zeros(16, env.num_actions))
        if t >= 100:
            vx.append(env.base_lin_vel[:, 0].mean())
    return float(np.mean(vx))


def test_with_a_stride_the_instruction_alone_walks_forward():
    """No policy at all (u = 0): the lift alone drifts back; the stride carries the robot forward."""
    without, with_stride = vx_with_zero_feedback(0.0), vx_with_zero_feedback(1.5)
    assert without < 0.05
    assert with_stride > without + 0.2 and with_stride > 0.15
