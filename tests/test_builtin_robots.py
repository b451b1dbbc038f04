"""The built-in robots beside the quadruped: seed 003's Bennett quadruped (closed-chain legs) and the small biped;
the page shows a biped with its own joint groups."""

import time

import mujoco
import numpy as np
import pytest
import torch
from pages import page_on

from leglab.app.lab.live import Lab
from leglab.core.config import EnvCfg
from leglab.core.env import VelocityEnv
from leglab.policies.ppo_cfg import PPOCfg
from leglab.robots import get_robot


def loop_gaps(env: VelocityEnv) -> np.ndarray:
    """(N, 4) distance between each leg's two anchors of its loop-closing `connect` constraint [m]."""
    m = env.sim.model
    xpos, xmat = env.sim.xpos, env.sim.xmat.reshape(env.num_envs, -1, 3, 3)
    gaps = []
    for e in range(m.neq):
        b1, b2 = m.eq_obj1id[e], m.eq_obj2id[e]
        p1 = xpos[:, b1] + np.einsum("nij,j->ni", xmat[:, b1], m.eq_data[e, 0:3])
        p2 = xpos[:, b2] + np.einsum("nij,j->ni", xmat[:, b2], m.eq_data[e, 3:6])
        gaps.append(np.linalg.norm(p1 - p2, axis=1))
    return np.stack(gaps, 1)


def test_the_bennett_quadruped_is_seed_003s():
    r = get_robot("bennett")
    m = r.load_model()
    assert m.body_subtreemass[1] == pytest.approx(13.8, abs=0.05)
    assert r.kp == (100.0,) * 12 and r.kd == (10.0,) * 12 and r.torque_limits == (33.5,) * 12
    assert np.allclose(np.degrees(r.default_pose[:3]), (45, 25, 20)), "the reptile start pose"
    assert m.neq == 4 and all(m.eq_type == mujoco.mjtEq.mjEQ_CONNECT), "one loop closure per leg"
    assert m.nq == 7 + 12 + 8, "two passive loop joints per leg between the actuated ones"
    # the Bennett conditions hold for the loop the model was built from
    from importlib import util
    from pathlib import Path

    spec = util.spec_from_file_location("mb", Path(__file__).parents[1] / "scripts" / "make_bennett.py")
    mb = util.module_from_spec(spec)
    spec.loader.exec_module(mb)
    assert np.sin(mb.ALPHA) / mb.A == pytest.approx(np.sin(mb.BETA) / mb.B)


def test_the_bennett_loops_stay_closed_under_load():
    env = VelocityEnv(EnvCfg(robot="bennett", num_envs=8, gait="trot", seed=3))
    assert loop_gaps(env).max() < 1e-5, "a reset starts with its loops closed"
    env.command.hold({"vx": 0.5, "vy": 0.0, "yaw": 0.0})
    gaps, lifted = [], 0.0
    for _ in range(int(5.0 / env.dt)):  # 5 s of trotting on the feedforward, the whole 13.8 kg on the loops
        env.step(torch.zeros(8, env.num_actions))
        gaps.append(loop_gaps(env).max())
        lifted = max(lifted, float(env.foot_pos[:, :, 2].max()))
    # the loops are closed by soft constraints (a 10 ms time constant at 5 ms steps): millimetres, not centimetres
    assert max(gaps) < 0.012 and np.median(gaps) < 0.006, f"loops opened by up to {max(gaps) * 1000:.1f} mm"
    assert lifted > 0.05, "the swing lifts the feet"
    assert env.unstable_count == 0


def test_the_biped_lifts_a_level_sole_and_has_seed_000s_gaits():
    r = get_robot("biped")
    m = r.load_model()
    assert r.num_joints == 12 and r.legs == ("L", "R") and set(r.kp) == {20.0} and set(r.kd) == {0.5}
    env = VelocityEnv(EnvCfg(robot="biped", num_envs=2, gait="walk"))
    assert env.gait_names == ("stand", "step", "walk", "level_walk", "march", "jump", "hop")
    d = mujoco.MjData(m)
    qadr, _ = r.joint_addresses(m)
    site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "L_foot")
    heights = []
    for lift in (0.0, 0.3):
        d.qpos[:] = m.key_qpos[0]
        d.qpos[qadr] = np.array(r.default_pose) + lift * np.array(r.joint_dirs)
        mujoco.mj_kinematics(m, d)
        heights.append(d.site_xpos[site].copy())
        assert d.site_xmat[site].reshape(3, 3)[2, 2] > 0.999, "the sole stays level"
    assert heights[1][2] - heights[0][2] > 0.04 and abs(heights[1][0] - heights[0][0]) < 0.01
    # a march lifts higher than a walk, a level walk lower
    lifts = dict(zip(env.gait_names, env.gait_lift, strict=True))
    assert lifts["march"] > lifts["walk"] > lifts["level_walk"]


def test_the_bipeds_jump_flies_longer_than_its_quick_hop_and_neither_is_penalised_for_rising():
    flights, periods = {}, {}
    for gait in ("jump", "hop", "walk"):
        env = VelocityEnv(EnvCfg(robot="biped", gait=gait, num_envs=2))
        env.command.hold({"vx": 0.0, "period_scale": 1.0, "amplitude_scale": 1.0}, gait)
        env.reset_now(np.arange(2))
        periods[gait] = float(env.period[0])
        airborne = []  # the schedule wants both feet off the ground
        for _ in range(int(round(2 * periods[gait] / env.dt))):
            env.step(torch.zeros(2, env.num_actions))
            airborne.append(not env.desired_contacts[0].any())
        flights[gait] = sum(airborne) * env.dt / 2  # per cycle [s]
        weights = env.cfg.rewards.for_gait(gait)
        if gait != "walk":
            assert weights["lin_vel_z_l2"] == 0.0 and weights["gait_contact"] > 1.0
    assert flights["walk"] == 0.0, "a walk always has a foot down"
    assert 0.08 < flights["hop"] < flights["jump"], f"flight per cycle [s]: {flights}"
    assert periods["hop"] < periods["jump"], "a hop is quick"


@pytest.mark.slow
def test_the_page_shows_a_biped_and_its_own_joint_groups(browser, tmp_path):
    cfg = EnvCfg(robot="biped", gait="walk", num_envs=8)
    lab = Lab(tmp_path, train_cfg=cfg, num_shown=2, ppo=PPOCfg(num_steps_per_env=8))
    with page_on(browser, lab) as (_, page):
        page.get_by_text("Plots", exact=True).first.click()  # a closed folder
        deadline = time.time() + 30
        while "R torques" not in page.inner_text("body"):
            assert time.time() < deadline, "no torque charts for the biped's legs"
            time.sleep(0.3)
        text = page.inner_text("body")
        assert "biped" in text and "L torques [N·m]" in text and "R torques [N·m]" in text
        assert "FL torques" not in text, "no quadruped leg groups"
        assert "L hip_pitch" in text or "L hip_pitch" in page.content(), "series named by the biped's joints"


def test_the_bennett_report_writes_its_targets_and_fig14(tmp_path):
    import json

    from leglab.app.outputs.bennett_report import BennettPlan, run_bennett_report

    plan = BennettPlan(
        env_steps=16 * 24, num_envs=16, seed=0, speeds=(0.5,), eval_s=0.5, eval_envs=2, trace_s=0.5
    )
    run_bennett_report(plan, tmp_path / "out", tmp_path / "runs", "leglab report bennett (test)", 1000.0)
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert s["seed_003_top_speed"] == 1.23 and s["target"] == {"vx": 0.5, "vx_error": 0.15, "survival": 0.95}
    assert [(r["terrain"], r["level"]) for r in s["rough_sweep"]] == [("rough", None), ("rough", 3)]
    assert {"vx_error", "survival"} <= set(s["flat"]) and isinstance(s["flat_target_met"], bool)
    assert (tmp_path / "out" / "fig14.png").stat().st_size > 20_000
    assert (
        "seed 003's 1.23 m/s" in (tmp_path / "out" / "README.md").read_text() or s["top_speed_rough"] is None
    )
