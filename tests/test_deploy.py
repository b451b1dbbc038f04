"""The deploy contract in policy.onnx, its refusals, and the plain-MuJoCo loop that uses nothing else."""

import json
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import onnx
import onnxruntime as ort
import pytest
import torch

from leglab.app.cli import main
from leglab.core.config import ActionCfg, EnvCfg
from leglab.core.env import VelocityEnv
from leglab.deploy.export import export_onnx
from leglab.deploy.metadata import KEY, SCHEMA_VERSION, MetadataError, deploy_metadata, read_metadata
from leglab.deploy.sim2sim import Controller, load_model, sim2sim
from leglab.policies.policy import build_actor, load_policy
from leglab.policies.ppo_cfg import PPOCfg
from leglab.robots import get_robot

EVAL_KEYS = {
    "vx_error",
    "vy_error",
    "yaw_error",
    "vx_mean",
    "survival",
    "contact_match",
    "checkpoint",
    "command",
}
QUADRUPED_XML = get_robot("quadruped").mjcf


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("deploy") / "tiny"
    assert main(["train", "--num-envs", "16", "--iterations", "2", "--run-dir", str(d), "--no-record"]) == 0
    return d


def tamper(src: Path, dst: Path, edit) -> Path:
    """Copy an ONNX file with its contract edited by `edit(meta)` (in place)."""
    model = onnx.load(str(src))
    prop = next(p for p in model.metadata_props if p.key == KEY)
    meta = json.loads(prop.value)
    edit(meta)
    prop.value = json.dumps(meta)
    onnx.save(model, str(dst))
    return dst


def test_every_run_writes_its_contract_and_the_graph_is_the_actor(run):
    meta = read_metadata(run / "policy.onnx")
    robot = get_robot("quadruped")
    assert meta["schema_version"] == SCHEMA_VERSION
    assert meta["joints"]["names"] == list(robot.joint_names)
    assert meta["joints"]["kp"] == list(robot.kp) and meta["joints"]["kd"] == list(robot.kd)
    assert meta["joints"]["torque_limits"] == pytest.approx(robot.torque_limits)
    assert meta["control"]["control_dt"] == pytest.approx(0.02) and meta["control"]["decimation"] == 4
    assert meta["action"]["type"] == "instruction" and meta["action"]["bound"] == pytest.approx(0.3)
    assert meta["policy"]["checkpoint"] == "model_1.pt" and meta["policy"]["method"] == "inl"
    terms = meta["observation"]["terms"]
    assert sum(t["dim"] for t in terms) == meta["observation"]["dim"] == meta["policy"]["input"]["shape"][1]
    assert next(t for t in terms if t["name"] == "velocity_command")["scale"] == [2.0, 2.0, 0.25]
    # the graph holds the normaliser: its output is the deterministic actor's on any observation
    env = VelocityEnv(EnvCfg(num_envs=3))
    policy = load_policy(run, env.get_observations(), env.num_actions)
    obs = env.get_observations()["actor"] + torch.randn(3, meta["observation"]["dim"])
    sess = ort.InferenceSession(str(run / "policy.onnx"))
    ours = np.concatenate([sess.run(None, {"obs": o[None].numpy()})[0] for o in obs])
    assert np.allclose(ours, policy(env.get_observations().apply(lambda _: obs)).numpy(), atol=1e-5)


def test_export_runs_none_of_the_live_actors_hooks(tmp_path):
    """rsl_rl's ONNX copy of the actor is a deep copy, hooks included. The lab hooks its training actor's layers
    to apply queued page changes; traced, they ran saves and checkpoint switches inside the TorchScript tracer,
    which then segfaulted in the soak test. The export must trace the layers alone and leave the actor's hooks."""
    from leglab.app.lab.live import drain_in_layers
    from leglab.policies.policy import LatentTap

    env = VelocityEnv(EnvCfg(num_envs=1))
    obs = env.get_observations()
    actor = build_actor(obs, PPOCfg(), env.num_actions)
    drained = [0]
    drain_in_layers(actor, lambda: drained.__setitem__(0, drained[0] + 1))
    tap = LatentTap(1)  # one world, as the tracer's dummy input: it would pass for a latent sample
    tap.attach(actor)
    path = export_onnx(actor, env, tmp_path / "policy.onnx", "inl", "model_0.pt", 0)
    assert drained[0] == 0, f"the export ran the lab's hook {drained[0]} times"
    assert tap.latest is None, "the export recorded its dummy input as a latent"
    assert read_metadata(path)["policy"]["checkpoint"] == "model_0.pt"
    with torch.inference_mode():
        actor(obs)
    assert drained[0] > 0 and tap.latest is not None, "the live actor keeps its hooks"
    # any other trace of a copy that still has the lab's hooks (rsl_rl's, a user's) does not drain either
    drained[0] = 0
    copy = actor.as_onnx(verbose=False)
    torch.jit.trace(copy, copy.get_dummy_inputs(), check_trace=False)  # the check reruns it untraced
    assert drained[0] == 0, "the lab's hook applied changes inside a trace"


def test_export_rewrites_the_file_and_show_prints_the_tables(run, tmp_path, capsys):
    out = tmp_path / "again.onnx"
    assert main(["export", str(run), "--out", str(out)]) == 0
    assert read_metadata(out) == read_metadata(run / "policy.onnx")
    assert main(["export", "--show", str(out)]) == 0
    text = capsys.readouterr().out
    assert "FL_calf_joint" in text and "velocity_command" in text and "2,2,0.25" in text


def test_sim2sim_gives_the_eval_keys_and_the_difference(run):
    r = subprocess.run(
        [sys.executable, "-m", "leglab", "sim2sim", str(run), "--seconds", "2", "--num-envs", "2", "--json"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout.strip().splitlines()[-1])
    assert EVAL_KEYS <= set(res) and {"eval_vx_error", "vx_error_diff"} <= set(res)
    assert res["num_envs"] == 2 and res["command"]["vx"] == 0.5 and 0.0 <= res["survival"] <= 1.0
    assert res["vx_error_diff"] == pytest.approx(res["vx_error"] - res["eval_vx_error"])


@pytest.mark.parametrize(
    "edit, field",
    [
        (lambda m: m["joints"]["names"].__setitem__(0, "FL_hip"), "joints.names"),
        (lambda m: m["robot"].__setitem__("model_sha256", "0" * 64), "robot.model_sha256"),
        (lambda m: m["control"].__setitem__("physics_dt", 0.004), "control.physics_dt"),
        (lambda m: m["control"].__setitem__("control_dt", 0.01), "control.control_dt"),
        (lambda m: m["joints"].pop("kp"), "joints.kp"),
        (lambda m: m.pop("evaluation"), "evaluation"),
        (lambda m: m.__setitem__("schema_version", SCHEMA_VERSION - 1), "older"),
        (lambda m: m["observation"].__setitem__("dim", 70), "observation.dim"),
        (lambda m: m["observation"]["terms"][0].__setitem__("name", "lidar"), "lidar"),
    ],
)
def test_a_tampered_contract_is_refused_naming_the_field(run, tmp_path, edit, field):
    bad = tamper(run / "policy.onnx", tmp_path / "bad.onnx", edit)
    with pytest.raises(MetadataError, match=field.replace(".", r"\.")):
        sim2sim(bad, QUADRUPED_XML, {}, seconds=0.1, worlds=1)


def test_a_file_without_a_contract_and_a_changed_model(run, tmp_path, capsys):
    plain = onnx.load(str(run / "policy.onnx"))
    del plain.metadata_props[:]
    onnx.save(plain, str(tmp_path / "plain.onnx"))
    with pytest.raises(MetadataError, match="re-export it with `leglab export RUN`"):
        sim2sim(tmp_path / "plain.onnx", QUADRUPED_XML, {}, seconds=0.1, worlds=1)
    # a model file that differs (heavier trunk) is refused, then run on request with a warning
    heavier = tmp_path / "quadruped.xml"
    heavier.write_text(QUADRUPED_XML.read_text().replace("<mujoco", "<!-- edited -->\n<mujoco", 1))
    assert main(["sim2sim", str(run), "--robot", str(heavier), "--seconds", "0.2", "--no-eval"]) == 2
    assert "robot.model_sha256" in capsys.readouterr().err
    cmd = ["sim2sim", str(run), "--robot", str(heavier), "--seconds", "0.2", "--num-envs", "1", "--no-eval"]
    assert main([*cmd, "--allow-model-change"]) == 0
    assert "warning: robot.model_sha256" in capsys.readouterr().err


@pytest.mark.parametrize(
    "robot, gait, action",
    [
        ("quadruped", "trot", {}),
        ("quadruped", "trot", {"stride": 1.5}),
        ("quadruped", "pace", {"stride": 1.0, "phase_lead": 0.1}),
        ("quadruped", "step", {}),  # a gait with its own lead (ActionCfg.gait_phase_leads)
        ("quadruped", "bound", {"kind": "joint"}),
        ("toy_biped", "walk", {"stride": 1.0}),
        ("quadruped", "trot", {"height_map": True}),  # a perceptive policy, on flat ground
        # gait-conditioned: mid-way through the start's fade
        ("quadruped", "step", {"gaits": ("step", "trot")}),
        # gait-conditioned pace: a stride gain of its own (ActionCfg.gait_strides)
        ("quadruped", "pace", {"gaits": ("trot", "pace")}),
        ("biped", "march", {}),  # a gait that lifts 1.6 × the nominal amplitude (Gait.lift)
    ],
)
def test_the_loop_observes_and_acts_as_the_env_does(toy, tmp_path, robot, gait, action):
    """Both from one state: the env's world 0 written into an MjData; observation and targets must agree
    (with a stride and a phase lead, the feedforward the contract describes is the env's)."""
    action = dict(action)
    cfg = EnvCfg(robot=robot, gait=gait, num_envs=2, height_map=action.pop("height_map", False))
    cfg.commands.gaits = action.pop("gaits", ())
    cfg.action = ActionCfg(**action)
    env = VelocityEnv(cfg)
    rng = np.random.default_rng(0)
    hold = {"vx": 0.4, "vy": -0.2, "yaw": 0.3, "period_scale": 1.2, "amplitude_scale": 0.8}
    env.command.hold(hold, gait)
    if cfg.commands.gaits:  # each world starts on the held gait, its feedforward fading in
        env.reset_now(np.arange(2))
        assert env.start_fade
    for _ in range(5):  # a state the policy would meet: moving, mid-gait, with a feedback
        env.step(torch.from_numpy(rng.normal(size=(2, env.num_actions)).astype(np.float32)))
    actor = build_actor(env.get_observations(), PPOCfg(), env.num_actions)
    meta = deploy_metadata(env, "inl", "model_0.pt", 0)
    model = load_model(meta, get_robot(robot).mjcf_text(), "<inline>")
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:] = env.sim.qpos[0], env.sim.qvel[0]
    mujoco.mj_forward(model, data)
    ids = np.arange(2)
    env.sim.set_state(ids, env.sim.qpos.copy(), env.sim.qvel.copy())  # sensors of this very state
    env_obs = env.observe_now()["actor"][0].numpy()

    ctrl = Controller(meta, model, gait, hold)
    ctrl.clock, ctrl.feedback = float(env.clock[0]), env.feedback[0].astype(np.float64)
    ctrl.fade = float(env.blend.progress[0])
    assert (ctrl.gain < 1.0) == bool(cfg.commands.gaits)
    assert np.allclose(ctrl.observe(data), env_obs, atol=1e-5)
    u = rng.normal(size=(2, env.num_actions)).astype(np.float32)
    assert np.allclose(ctrl.act(u[0]), env.joint_targets(u)[0], atol=1e-5)
    # and the exported graph takes that observation
    path = export_onnx(actor, env, tmp_path / "p.onnx", "inl", "model_0.pt", 0)
    out = ort.InferenceSession(str(path)).run(None, {"obs": env_obs[None]})[0]
    assert out.shape == (1, env.num_actions)


def test_sim2sim_runs_an_inline_robot(toy, tmp_path):
    from leglab.policies.train import Trainer

    cfg = EnvCfg(robot="toy_biped", gait="walk", num_envs=8)
    trainer = Trainer(cfg, PPOCfg(num_steps_per_env=8), tmp_path / "biped", quiet=True)
    trainer.run(iterations=1)
    res = sim2sim(tmp_path / "biped" / "policy.onnx", toy.xml, {"vx": 0.2}, seconds=1.0, worlds=2)
    assert res["command"]["gait"] == "walk" and res["command"]["vx"] == 0.2 and res["num_envs"] == 2
    assert np.isfinite(res["vy_error"]) or res["survival"] == 0.0
