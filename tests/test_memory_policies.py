"""The policy family (`--policy mlp|lstm|window|huwo|oracle`): memory at resets, rsl_rl's trajectory
mini-batches, learning on a tiny task, HuWo's world model, and ONNX export with the memory explicit."""

import json

import numpy as np
import onnxruntime as ort
import pytest
import torch
from rsl_rl.storage import RolloutStorage
from tensordict import TensorDict

from leglab.core.config import EnvCfg
from leglab.core.env import VelocityEnv
from leglab.deploy.export import export_onnx
from leglab.policies.policy import build_actor
from leglab.policies.ppo_cfg import POLICIES, PPOCfg
from leglab.policies.train import Trainer

TINY = dict(memory_dim=32, blocks=1, heads=2, memory=4)
"""sizes small enough for the suite; the defaults are Table 1's"""
MEMORY_KINDS = ("lstm", "window", "huwo")


def fake_obs(n: int, t: int = 1, seed: int = 0) -> list[TensorDict]:
    g = torch.Generator().manual_seed(seed)
    return [
        TensorDict(
            {"actor": torch.randn(n, 12, generator=g), "critic": torch.randn(n, 16, generator=g)},
            batch_size=[n],
        )
        for _ in range(t)
    ]


def actor_of(kind: str, obs: TensorDict, num_actions: int = 3):
    torch.manual_seed(0)
    return build_actor(obs, PPOCfg.for_policy(kind, **TINY), num_actions).eval()


@pytest.mark.parametrize("kind", MEMORY_KINDS)
def test_a_finished_worlds_memory_is_blank_and_the_others_keep_theirs(kind):
    steps = fake_obs(2, 6)
    actor, fresh = actor_of(kind, steps[0]), actor_of(kind, steps[0])
    with torch.inference_mode():
        for obs in steps[:5]:
            actor(obs)
        actor.reset(torch.tensor([1, 0]))
        after = actor(steps[5])
        first = fresh(steps[5])  # a policy that has seen nothing but this step
    assert torch.allclose(after[0], first[0], atol=1e-6), "world 0's episode ended: it remembers nothing"
    assert not torch.allclose(after[1], first[1], atol=1e-3), "world 1 goes on remembering its episode"


def rollout(actor, steps: list[TensorDict], dones: torch.Tensor, reset: bool = True) -> RolloutStorage:
    """Store a rollout as rsl_rl's PPO does: the memory before each step, the action, then the resets."""
    n = steps[0].batch_size[0]
    storage = RolloutStorage("rl", n, len(steps), steps[0], [3])
    for t, obs in enumerate(steps):
        with torch.inference_mode():
            tr = RolloutStorage.Transition()
            tr.hidden_states = (actor.get_hidden_state(), None)
            tr.actions = actor(obs)
            tr.observations, tr.dones = obs, dones[t]
            tr.rewards, tr.values = torch.zeros(n), torch.zeros(n, 1)
            tr.actions_log_prob = torch.zeros(n)
            tr.distribution_params = (tr.actions, torch.ones_like(tr.actions))
            storage.add_transition(tr)
            if reset:
                actor.reset(dones[t])
    return storage


@pytest.mark.parametrize("kind", MEMORY_KINDS)
def test_a_trajectory_minibatch_replays_the_rollout_and_never_crosses_a_reset(kind):
    steps = fake_obs(3, 10, seed=1)
    dones = torch.zeros(10, 3, dtype=torch.long)
    dones[3, 0] = dones[6, 1] = dones[7, 1] = 1  # world 2 runs through; world 1 ends twice
    actor = actor_of(kind, steps[0])
    with torch.inference_mode():  # the rollout starts mid-episode: its first trajectories start from memory
        for obs in fake_obs(3, 3, seed=2):
            actor(obs)
    storage = rollout(actor, steps, dones)
    # the mini-batch cuts trajectories at the dones and starts each from its stored memory
    batch = next(storage.recurrent_mini_batch_generator(1, 1))
    assert batch.masks.shape[1] == 3 + 3, "one trajectory per world plus one per episode end"
    with torch.no_grad():
        replay = actor(batch.observations, masks=batch.masks, hidden_state=batch.hidden_states[0])
    err = (replay - batch.actions).abs().max().item()
    assert err < 1e-5, f"the update saw other actions than the rollout took ({err:.2g})"
    # change world 0's first episode: its second episode's replay must not see it
    storage.observations[:4, 0] = storage.observations[:4, 0] + 1.0
    batch = next(storage.recurrent_mini_batch_generator(1, 1))
    with torch.no_grad():
        changed = actor(batch.observations, masks=batch.masks, hidden_state=batch.hidden_states[0])
    assert (changed[:4, 0] - replay[:4, 0]).abs().max() > 1e-3, "the changed steps replay differently"
    assert torch.allclose(changed[4:, 0], replay[4:, 0], atol=1e-6), "memory leaked across the reset"
    assert torch.allclose(changed[:, 1:], replay[:, 1:], atol=1e-6)


def test_the_rollouts_key_value_cache_is_exact_and_refilled_after_the_parameters_change():
    """The Transformer-XL's rollout projects only each new step's keys and values and caches the memory's;
    its actions equal those of a policy that projects the whole memory at every step, also after an update
    changed the parameters (the cache is then refilled from the carried memory)."""
    steps = fake_obs(3, 8, seed=3)
    cached, plain = actor_of("huwo", steps[0]), actor_of("huwo", steps[0])
    plain.encoder.forward = lambda x, state, cache=None: type(plain.encoder).forward(plain.encoder, x, state)
    with torch.inference_mode():
        for t, obs in enumerate(steps):
            if t == 4:  # an update between two rollouts, in place as an optimizer's step
                with torch.no_grad():
                    for p in cached.encoder.parameters():
                        p.add_(0.05 * torch.randn_like(p))
                plain.load_state_dict(cached.state_dict())
            a, b = cached(obs), plain(obs)
            assert (a - b).abs().max() < 1e-5, f"step {t}: the cache changed the actions"


@pytest.mark.slow
@pytest.mark.parametrize("kind", [k for k in POLICIES if k != "mlp"])  # the MLP: tests/test_learning.py
def test_each_policy_kind_learns_on_a_tiny_task(kind, tmp_path):
    extra = {"estimator_lr": 1e-3, "regression_lr": 1e-3} if kind == "huwo" else {}
    ppo = PPOCfg.for_policy(kind, num_steps_per_env=16, **TINY, **extra)
    cfg = EnvCfg(num_envs=32, height_scan=kind in ("oracle", "huwo"))
    trainer = Trainer(cfg, ppo, tmp_path / kind, quiet=True)
    stats = []
    trainer.listeners.append(stats.append)
    trainer.run(iterations=18)
    rewards = np.array([s.mean_reward for s in stats[1:]])
    assert rewards[-3:].mean() > rewards[:3].mean() + 0.3, f"{kind} did not learn: rewards {rewards.round(2)}"
    if kind == "huwo":
        losses = [s.extras["loss_dict"] for s in stats]
        assert losses[-1]["reconstruction"] < 0.5 * losses[0]["reconstruction"], "z_t moves toward h_t"
        assert losses[-1]["dynamics_nll"] < losses[0]["dynamics_nll"]
        # measured on each rollout before the model trains on it: held-out steps
        assert losses[-1]["dynamics_mse"] < 0.85 * losses[-1]["constant_mse"], (
            f"the dynamics head predicts s_t+1 no better than a constant ({losses[-1]})"
        )
    assert (tmp_path / kind / "policy.onnx").is_file()


@pytest.mark.parametrize("kind", ["lstm", "huwo", "window"])
def test_onnx_carries_the_memory_and_matches_torch(kind, tmp_path):
    env = VelocityEnv(EnvCfg(num_envs=1, height_scan=kind == "huwo"))
    actor = actor_of(kind, env.get_observations(), env.num_actions)
    path = export_onnx(actor, env, tmp_path / "policy.onnx", "inl", "model_0.pt", 0, kind)
    sess = ort.InferenceSession(str(path))
    meta = json.loads(sess.get_modelmeta().custom_metadata_map["leglab.deploy"])
    assert meta["policy"]["kind"] == kind and meta["policy"]["state"], "the contract lists the memory"
    state = {s["name"]: np.zeros(s["shape"], np.float32) for s in meta["policy"]["state"]}
    obs, worst = env.get_observations(), 0.0
    for _ in range(15):
        with torch.inference_mode():
            a = actor(obs).numpy()
        outs = sess.run(None, {"obs": obs["actor"].numpy(), **state})
        state = {s["name"]: v for s, v in zip(meta["policy"]["state"], outs[1:], strict=True)}
        worst = max(worst, float(np.abs(outs[0] - a).max()))
        obs, _, done, _ = env.step(torch.from_numpy(a))
        with torch.inference_mode():
            actor.reset(done)
    assert worst < 1e-4, f"onnxruntime and torch differ by {worst:.2g}"


def test_an_oracle_reads_the_ground_around_its_feet_and_blind_policies_do_not():
    env = VelocityEnv(EnvCfg(num_envs=2, height_scan=True, terrain="stairs_up", terrain_level=6))
    obs = env.get_observations()
    scan = obs["privileged"][:, env.privileged_obs.slice("height_scan")]
    assert scan.shape == (2, 4 * 5) and scan.abs().max() > 0
    oracle = build_actor(obs, PPOCfg.for_policy("oracle"), env.num_actions)
    mlp = build_actor(obs, PPOCfg.for_policy("mlp"), env.num_actions)
    assert oracle.obs_dim == obs["actor"].shape[1] + obs["privileged"].shape[1]
    assert mlp.obs_dim == obs["actor"].shape[1]


def test_an_unknown_policy_lists_the_families():
    with pytest.raises(ValueError, match="policies: mlp, lstm, window, huwo, oracle"):
        PPOCfg.for_policy("gru")


def test_the_cli_names_runs_by_policy_and_refuses_ablations_of_others():
    from leglab.app.cli import Train

    t = Train(policy="huwo", no_regression=True, memory_dim=32, heads=2)
    ppo = t.ppo_cfg()
    assert (ppo.policy, ppo.estimator, ppo.regression, ppo.memory_dim) == ("huwo", True, False, 32)
    assert ppo.learning_rate == 1e-4 and ppo.entropy_coef == 1e-5, "Table 1's PPO rate and entropy"
    assert t.env_cfg().height_scan, "huwo's critic reads the ground around the feet"
    assert t.run_name("instruction") == "instruction_huwo_no_regression"
    assert Train(policy="huwo", no_wm=True).ppo_cfg().estimator is False
    with pytest.raises(ValueError, match="ablate huwo"):
        Train(policy="lstm", no_wm=True).ppo_cfg()
    with pytest.raises(ValueError, match="multiple of --heads"):
        Train(policy="huwo", memory_dim=30).ppo_cfg()


def test_every_layer_calls_the_labs_drain_in_its_forward_and_its_backward():
    from leglab.app.lab.live import drain_in_layers

    net = torch.nn.Sequential(torch.nn.Linear(3, 4), torch.nn.ELU(), torch.nn.Linear(4, 1))
    phase, calls = ["forward"], []
    drain_in_layers(net, lambda: calls.append(phase[0]))
    y = net(torch.randn(5, 3)).sum()
    phase[0] = "backward"
    y.backward()
    assert calls == ["forward"] * 2 + ["backward"] * 2  # the two Linear layers; ELU holds no weights


def test_the_lab_applies_a_slider_change_inside_huwos_world_model_update(tmp_path):
    """HuWo's update runs for seconds with no env step: a change queued as its world-model phase starts is in
    the sim's command before that phase ends."""
    from leglab.app.lab.live import Lab
    from leglab.app.lab.source import Change

    ppo = PPOCfg.for_policy("huwo", num_steps_per_env=8, **TINY)
    lab = Lab(tmp_path, train_cfg=EnvCfg(num_envs=8), num_shown=2, ppo=ppo, record=False)
    alg, seen = lab.trainer.runner.alg, []
    world_model_update = alg.world_model_update

    def queued_at_start():
        lab.apply(Change("vx", 0.37, worlds=np.array([1])))
        losses = world_model_update()
        seen.append(float(lab.env.command.cmd[1, 0]))
        return losses

    alg.world_model_update = queued_at_start
    lab.trainer.run(iterations=1)
    assert seen == [pytest.approx(0.37)]
    assert list(lab.buffer.gaps) == [lab.trainer.last_stats.learn_s], "the page plays on through updates"


@pytest.mark.slow
def test_the_latent_plot_shows_a_huwo_policys_memory_units(browser, tmp_path):
    import time

    from pages import page_on

    from leglab.app.lab.live import Lab

    ppo = PPOCfg.for_policy("huwo", num_steps_per_env=8, **TINY)
    lab = Lab(tmp_path, train_cfg=EnvCfg(num_envs=8, height_scan=True), num_shown=2, ppo=ppo)
    with page_on(browser, lab) as (_, page):
        page.get_by_text("Plots", exact=True).first.click()
        page.get_by_text("latent neurons (transformer latent z_t)").wait_for(timeout=30_000)
        deadline = time.time() + 30
        while lab.latents.latest is None:
            assert time.time() < deadline, "no latents sampled from the huwo actor"
            time.sleep(0.2)
        assert lab.latents.latest.shape == (8, TINY["memory_dim"]), "the units are the memory latent z_t"
        assert "unit 0" in page.content()


@pytest.mark.slow
def test_the_huwo_report_writes_its_figures_and_the_ranking_keys(tmp_path):
    from leglab.app.outputs.huwo_report import TERRAINS, HuwoPlan, run_huwo_report

    plan = HuwoPlan.make(True, 2 * 24 * 32, 32, 0, ("mlp", "huwo"), False)
    plan.eval_seconds = plan.course_seconds = 1.5
    s = run_huwo_report(plan, tmp_path / "out", tmp_path / "runs", "test", 1.0)
    for name in ("README.md", "summary.json", "fig4.png", "fig5.png", "fig6.png"):
        assert (tmp_path / "out" / name).stat().st_size > 0
    saved = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert set(saved["vx_error_median"]) == set(TERRAINS) == {"plane", "slope", "stairs", "discrete"}
    assert set(saved["vx_error_median"]["stairs"]) == {"mlp", "huwo"}
    assert all(np.isfinite(v) for t in saved["vx_error_median"].values() for v in t.values())
    assert s["fig6"]["method"] == "huwo" and len(s["fig6"]["units"]) == 6
    # a second call reuses the runs and their evaluations (kept per checkpoint): nothing retrains or reruns
    evals = [tmp_path / "runs" / f"{m}_s0" / "evals.json" for m in ("mlp", "huwo")]
    written = [len(json.loads(e.read_text())) == len(TERRAINS) and e.stat().st_mtime_ns for e in evals]
    again = run_huwo_report(plan, tmp_path / "out", tmp_path / "runs", "test", 1.0)
    assert all(m["train_wall_s_this_call"] == 0.0 for m in again["methods"].values())
    assert all(written) and [e.stat().st_mtime_ns for e in evals] == written, (
        "the second call evaluated again"
    )
    assert again["vx_error_median"] == saved["vx_error_median"]


def test_the_huwo_report_trains_the_robot_it_is_given_on_its_default_gait(tmp_path):
    from leglab.app.outputs.huwo_report import HuwoPlan, train

    with pytest.raises(ValueError, match="valid robots: bennett, biped, quadruped"):
        HuwoPlan.make(True, None, None, 0, ("mlp",), False, robot="robodog")
    plan = HuwoPlan.make(True, 24 * 32, 32, 0, ("mlp",), False, robot="biped")
    train(plan, "mlp", tmp_path / "mlp")
    env = json.loads((tmp_path / "mlp" / "config.json").read_text())["env"]
    assert (env["robot"], env["gait"], env["terrain"]) == ("biped", "walk", "grid")
    assert HuwoPlan.make(True, None, None, 0, ("mlp",), False).robot == "quadruped"


def test_the_ranking_target_compares_huwo_with_mlp_lstm_and_oracle():
    from leglab.app.outputs.huwo_report import ranking

    vx = {"stairs": {"mlp": 0.3, "lstm": 0.25, "huwo": 0.2, "oracle": 0.18}}
    vx["discrete"] = {"mlp": 0.3, "lstm": 0.25, "huwo": 0.2, "oracle": 0.15}
    r = ranking(vx | {"plane": {}, "slope": {}})
    assert r["stairs"]["met"] is True
    assert r["discrete"]["huwo_within_20pct_of_oracle"] is False and r["discrete"]["met"] is False
    assert ranking({"stairs": {"mlp": 0.3}, "discrete": {}}) == {}, "not judged without the four methods"


def test_the_ablation_paragraph_compares_only_what_was_trained():
    from leglab.app.outputs.huwo_plots import ablation_table
    from leglab.app.outputs.huwo_report import TERRAINS

    def summary(vx: dict[str, float]) -> dict:
        return {
            "methods": {m: {"final_mean_level": 1.0} for m in vx},
            "vx_error_median": {t: dict(vx) for t in TERRAINS},
        }

    lone = "\n".join(ablation_table(summary({"mlp": 0.3, "huwo": 0.2})))
    assert "no comparison" in lone and "as in the paper" not in lone, "one variant is not the paper's finding"
    two = "\n".join(ablation_table(summary({"huwo": 0.25, "huwo_no_wm": 0.2})))
    assert "huwo_no_wm's is the lowest, unlike the paper, by 0.050 m/s" in two


@pytest.mark.slow
def test_a_student_with_memory_learns_its_privileged_teachers_actions_and_latent(tmp_path):
    from leglab.app.cli import compare_with_teacher

    cfg = EnvCfg(num_envs=32, height_scan=True)
    Trainer(cfg, PPOCfg.for_policy("oracle", num_steps_per_env=16), tmp_path / "teacher", quiet=True).run(
        iterations=4
    )
    student = Trainer(
        cfg, PPOCfg.for_policy("lstm", num_steps_per_env=16), tmp_path / "student", quiet=True,
        teacher=tmp_path / "teacher",
    )  # fmt: skip
    losses = []
    student.listeners.append(lambda s: losses.append(s.extras["loss_dict"]))
    student.run(iterations=12)
    first, last = losses[0], losses[-1]
    assert last["behavior"] < 0.6 * first["behavior"], f"the student does not clone the teacher: {losses}"
    assert last["latent"] < 0.75 * first["latent"], (
        "the history encoder does not regress the teacher's latent"
    )
    res = compare_with_teacher(tmp_path / "student", tmp_path / "teacher", cfg, seconds=1.0)
    assert set(res) == {"command", "student", "teacher"} and 0 <= res["student"]["survival"] <= 1
    assert (tmp_path / "student" / "teacher_comparison.json").is_file()
    with pytest.raises(ValueError, match="memory policy"):
        Trainer(cfg, PPOCfg.for_policy("mlp"), tmp_path / "s2", quiet=True, teacher=tmp_path / "teacher")
