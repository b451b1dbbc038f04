"""Bring your own robot: detection on inline toys whose names mean nothing, and the one-line errors."""

import json

import mujoco
import numpy as np
import pytest
import torch
from robot_fixtures import NOT_LEGGED, ONE_LEG, ant, toy, urdf

from leglab.app.cli import main
from leglab.core.config import EnvCfg
from leglab.core.env import VelocityEnv
from leglab.robots import get_robot
from leglab.robots.detect import NotLegged, detect


def write(tmp_path, name: str, text: str):
    p = tmp_path / name
    p.write_text(text)
    return p


def stands(robot_path: str, seconds: float = 5.0, robot_cfg=None) -> tuple[float, float]:
    """Lowest trunk height over its standing height, and the lowest up-axis z, under a zero command."""
    env = VelocityEnv(EnvCfg(robot=robot_path, robot_cfg=robot_cfg, num_envs=4, gait="stand", seed=1))
    env.command.cmd[:] = 0.0
    low, up = np.inf, np.inf
    for _ in range(int(seconds / env.dt)):
        _, _, done, _ = env.step(torch.zeros(4, env.num_actions))
        assert not done.any(), "a standing robot fell"
        low, up = min(low, env.height.min()), min(up, env.up_z.min())
    return low / env.robot.base_height, up


@pytest.mark.parametrize("legs", [2, 4, 6])
def test_legs_are_found_and_ordered_by_geometry_not_by_name(tmp_path, legs):
    path = write(tmp_path, f"toy{legs}.xml", toy(legs, order_seed=legs))
    det = detect(path)
    r = det.robot
    assert r.num_feet == legs and r.num_joints == 3 * legs
    assert (
        r.legs == {2: ("L", "R"), 4: ("FL", "FR", "RL", "RR"), 6: ("FL", "FR", "ML", "MR", "RL", "RR")}[legs]
    )
    # the policy's leg order follows the feet's places under the trunk, whatever the file's order
    model = r.load_model()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    feet = np.array(
        [data.site_xpos[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, s)] for s in r.foot_sites]
    )
    assert np.all(feet[0::2, 1] > 0) and np.all(feet[1::2, 1] < 0), "left before right"
    if legs > 2:
        assert np.all(np.diff(feet[0::2, 0]) < 0), "front to back"
    # each leg is abduction, hip, knee from the trunk down; the lift folds hip and knee, not the abduction
    for k in range(legs):
        own = [j for j, leg in zip(r.joint_names, r.leg_of_joint, strict=True) if leg == k]
        assert [j[-1] for j in own] == ["a", "b", "c"] and len({j[:-1] for j in own}) == 1
    dirs = np.array(r.joint_dirs).reshape(legs, 3)
    assert np.allclose(dirs[:, 0], 0, atol=0.05) and np.allclose(dirs[:, 1], 1) and np.all(dirs[:, 2] < -1.5)
    # no keyframe: the reference pose clipped into the ranges; gains from the position actuators
    assert np.allclose(r.default_pose, [0.0, 0.3, -0.6] * legs)
    assert r.kp == (12.0,) * r.num_joints and r.torque_limits == (6.0,) * r.num_joints
    assert any("no home/stand/default keyframe" in n for n in det.notes)


def test_a_toy_with_no_sensors_keyframe_or_floor_gets_them_and_stands(tmp_path):
    path = write(tmp_path, "bare.xml", toy(4, sensors=True))
    r = detect(path).robot
    model = r.load_model()
    names = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_SENSOR, i) for i in range(model.nsensor)}
    assert {"gyro", "local_linvel", "upvector", r.trunk_sensor, *r.foot_sensors} <= names
    assert (
        model.geom_type[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, r.floor_geom)]
        == mujoco.mjtGeom.mjGEOM_PLANE
    )
    assert model.nkey == 1 and model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert 0.2 < r.base_height < 0.3
    low, up = stands(str(path))
    assert low > 0.85 and up > 0.98


def test_motor_actuators_become_pd_with_gains_from_mass_and_torque(tmp_path):
    path = write(tmp_path, "motor.xml", toy(2, actuators="motor"))
    det = detect(path)
    r = det.robot
    model = r.load_model()
    assert np.all(model.actuator_biastype == mujoco.mjtBias.mjBIAS_AFFINE), "position servos now"
    assert r.torque_limits == (6.0,) * 6, "gear 6 × ctrlrange 1"
    static = det.mass * 9.81 * 0.24 / 2  # the trunk-to-foot reach is about 0.24 m
    assert all(k == pytest.approx(min(6.0 / 0.5, static / 0.2), rel=0.15) for k in r.kp)
    assert all(d == pytest.approx(k / 30) for k, d in zip(r.kp, r.kd, strict=True))
    assert any("motor actuators: replaced" in n for n in det.notes)
    low, up = stands(str(path))
    assert low > 0.85 and up > 0.98


def test_a_light_robot_on_heavy_rotors_gets_gains_its_joints_follow_and_a_pose_its_feet_can_lift_from(
    tmp_path,
):
    # the MuJoCo Ant's case: 0.6 kg on joints of armature 1, and ankles whose clipped reference pose sits on
    # the limit the lift runs into. Before: kp 6 (a 2.5 rad/s loop) and ankles on the limit, feet never up
    path = write(tmp_path, "insect.xml", ant())
    det = detect(path)
    r = det.robot
    model = r.load_model()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    full = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, full)
    inertia = np.diag(full)[r.joint_addresses(model)[1]]
    kp, kd, tau = (np.array(v) for v in (r.kp, r.kd, r.torque_limits))
    assert np.all((np.sqrt(kp / inertia) >= 30 - 1e-6) | np.isclose(kp, tau / 0.5)), kp
    assert np.all(kd / (2 * np.sqrt(kp * inertia)) >= 0.5 - 1e-6), kd
    assert any("raised against the joints' own inertia" in n for n in det.notes)
    ankles = np.array([n.startswith("m") for n in r.joint_names])
    lo, hi = model.jnt_range[r.joint_ids(model)][ankles].T
    pose, lift = np.array(r.default_pose)[ankles], np.array(r.joint_dirs)[ankles]
    room = np.where(lift > 0, hi - pose, pose - lo)
    assert np.allclose(room, 0.35, atol=1e-6), room
    assert any("moved off a joint limit" in n for n in det.notes)
    # and so the trot's swing lifts the feet: a scheduled swing foot is off the ground
    env = VelocityEnv(EnvCfg(robot=str(path), gait="trot", num_envs=4, seed=1))
    env.command.hold({"vx": 0.0, "vy": 0.0, "yaw": 0.0}, "trot")
    env.reset_now(np.arange(4))
    air = []
    for t in range(150):
        env.step(torch.zeros(4, env.num_actions))
        swing = ~env.desired_contacts
        if t > 25 and swing.any():
            air.append((~env.contacts & swing).sum() / swing.sum())
    assert np.mean(air) > 0.8, np.mean(air)  # 0.42 with the old gains, 0.0 with the ankles on their limit


def test_joints_with_no_actuator_get_pd_with_a_stated_torque_limit(tmp_path):
    path = write(tmp_path, "none.xml", toy(6, actuators="none"))
    det = detect(path)
    r = det.robot
    assert r.load_model().nu == 18
    stated = [n for n in det.notes if "no torque limit in the model" in n]
    assert stated and f"{r.torque_limits[0]:.1f} N·m" in stated[0]
    low, up = stands(str(path))
    assert low > 0.85 and up > 0.98


def test_arms_and_a_keyframe(tmp_path):
    path = write(tmp_path, "arms.xml", toy(2, arms=True, keyframe=True, floor=True))
    det = detect(path)
    r = det.robot
    assert r.num_joints == 6 and set(det.held) == {"w0", "w1"}, "the arms are held, not driven"
    assert any(n.startswith("not feet") and "v0" in n and "v1" in n for n in det.notes), "hands are not feet"
    assert any("keyframe 'Stand_pose'" in n for n in det.notes) and r.floor_geom == "ground"
    model = r.load_model()
    arm = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "w0")
    assert model.jnt_stiffness[arm] > 0 and model.nu == 6
    env = VelocityEnv(EnvCfg(robot=str(path), num_envs=2, gait="stand"))
    assert env.num_actions == 6 and env.qadr.max() < model.nq and 7 + 6 < model.nq
    for _ in range(100):
        env.step(torch.zeros(2, 6))
    assert abs(float(env.sim.qpos[0, model.jnt_qposadr[arm]])) < 0.2, "the arm stayed near its default"


def test_held_joints_join_the_action_when_the_override_asks(tmp_path):
    path = write(tmp_path, "arms.xml", toy(2, arms=True, keyframe=True, floor=True))
    cfg = write(tmp_path, "o.json", json.dumps({"control": ["w0", "w1"]}))
    r = get_robot(str(path), cfg)
    assert r.num_joints == 8 and r.joint_names[-2:] == ("w0", "w1") and r.joint_dirs[-2:] == (0.0, 0.0)
    assert r.leg_of_joint[-2:] == (0, 1), "each arm grouped with the leg on its side"
    model = r.load_model()
    assert (
        model.nu == 8 and model.jnt_stiffness[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "w0")] == 0
    )
    env = VelocityEnv(EnvCfg(robot=str(path), robot_cfg=str(cfg), num_envs=2, gait="stand"))
    env.step(torch.zeros(2, 8))
    bad = write(tmp_path, "bad.json", json.dumps({"control": ["j0b"]}))
    with pytest.raises(ValueError, match="control names j0b, which are not held joints; held: w0, w1"):
        get_robot(str(path), bad)


def test_a_urdf_gets_a_floating_base_and_its_effort_limits(tmp_path):
    path = write(tmp_path, "bot.urdf", urdf())
    det = detect(path)
    r = det.robot
    assert r.num_feet == 4 and r.num_joints == 8 and r.torque_limits == (8.0,) * 8
    assert any("free joint added" in n for n in det.notes)
    assert stands(str(path), seconds=3.0)[1] > 0.95


def test_every_robot_steps_at_the_tasks_5_ms_so_its_policy_runs_at_50_hz_unless_the_override_says(tmp_path):
    path = write(tmp_path, "bot.urdf", urdf())  # a URDF gets MuJoCo's 2 ms explicit Euler
    assert mujoco.MjSpec.from_file(str(path)).compile().opt.timestep == 0.002
    det = detect(path)
    assert any("2 ms EULER step → 5 ms implicitfast" in n for n in det.notes)
    env = VelocityEnv(EnvCfg(robot=str(path), num_envs=2, gait="stand"))
    assert env.dt == pytest.approx(0.02) and env.max_episode_length == 1000
    cfg = write(tmp_path, "o.json", json.dumps({"timestep": 0.0025}))
    assert get_robot(str(path), cfg).load_model().opt.timestep == 0.0025
    with pytest.raises(ValueError, match="timestep must be a positive number of seconds, got -1"):
        get_robot(str(path), write(tmp_path, "bad.json", json.dumps({"timestep": -1})))


def test_a_urdf_with_inertias_mujoco_refuses_is_balanced_once_and_its_saved_model_compiles(tmp_path):
    # izz > ixx + iyy: MuJoCo refuses the link unless balanceinertia is on (pybullet's mini cheetah)
    bad = urdf().replace(
        '<inertia ixx="1e-4" iyy="1e-4" izz="1e-4"', '<inertia ixx="1e-4" iyy="1e-4" izz="5e-4"'
    )
    path = write(tmp_path, "lopsided.urdf", bad)
    with pytest.raises(ValueError, match="balanceinertia"):
        mujoco.MjSpec.from_file(str(path)).compile()
    det = detect(path)
    assert any("balanced by MuJoCo's balanceinertia" in n for n in det.notes)
    model = mujoco.MjSpec.from_string(det.robot.xml).compile()  # the saved model needs no flag
    inertia = np.sort(model.body_inertia[1:], axis=1)
    assert np.all(inertia[:, 0] + inertia[:, 1] >= inertia[:, 2] * (1 - 1e-9))
    assert det.robot.num_joints == 8
    assert not any("balanceinertia" in n for n in detect(write(tmp_path, "ok.urdf", urdf())).notes)


def test_what_is_not_a_legged_robot_says_what_is_missing(tmp_path):
    with pytest.raises(NotLegged, match="no free joint"):
        detect(write(tmp_path, "arm.xml", NOT_LEGGED))
    with pytest.raises(NotLegged, match="1 foot found, two or more"):
        detect(write(tmp_path, "one.xml", ONE_LEG))
    with pytest.raises(FileNotFoundError, match="no robot file .*missing.xml"):
        get_robot(str(tmp_path / "missing.xml"))
    with pytest.raises(ValueError, match=r"cannot load .*broken.xml: .*"):
        detect(write(tmp_path, "broken.xml", "<mujoco><worldbody><body></mujoco>"))
    with pytest.raises(ValueError, match="valid robots: bennett, biped, quadruped.* or a path"):
        get_robot("go3")


def test_inspect_writes_an_override_file_that_comes_back(tmp_path, capsys):
    path = write(tmp_path, "t.xml", toy(4))
    assert main(["robots", "inspect", str(path)]) == 0
    out = capsys.readouterr().out
    assert "4 legs, 12 leg joints" in out and "FL: foot body" in out
    cfg_file = tmp_path / "t.leglab.json"
    o = json.loads(cfg_file.read_text())
    o["kp"]["j0b"], o["name"] = 20.0, "mytoy"
    cfg_file.write_text(json.dumps(o))
    r = get_robot(str(path), cfg_file)
    assert r.name == "mytoy" and r.kp[r.joint_names.index("j0b")] == 20.0
    o["wings"] = 2
    cfg_file.write_text(json.dumps(o))
    assert main(["robots", "inspect", str(path), "--robot-cfg", str(cfg_file)]) == 2
    err = capsys.readouterr().err
    assert (
        "t.leglab.json: unknown keys wings; valid keys: name, trunk" in err
        and len(err.strip().splitlines()) == 1
    )


def test_collision_meshes_are_reported_and_fitted_on_request(tmp_path):
    cube = " ".join(f"{x} {y} {z}" for x in (-0.02, 0.02) for y in (-0.02, 0.02) for z in (-0.02, 0.02))
    xml = toy(4).replace("<worldbody>", f'<asset><mesh name="m" vertex="{cube}"/></asset><worldbody>')
    xml = xml.replace('type="sphere" size="0.02" mass="0.05"', 'type="mesh" mesh="m" mass="0.05"')
    path = write(tmp_path, "meshy.xml", xml)
    det = detect(path)
    assert len(det.slow_meshes) == 4 and any('"collision": "primitive"' in n for n in det.notes)
    cfg = write(tmp_path, "o.json", json.dumps({"collision": "primitive"}))
    fitted = get_robot(str(path), cfg)
    model = fitted.load_model()
    feet = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, g) for g in fitted.foot_geoms]
    assert all(model.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE for g in feet)
