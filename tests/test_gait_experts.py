"""One MLP per gait (policies.gait_experts): routing, isolation, the lab's latent tap, export and the CLI."""

from __future__ import annotations

import numpy as np
import onnxruntime as ort
import pytest
import torch

from leglab.app.train_cmd import Train
from leglab.core.config import EnvCfg
from leglab.core.env import VelocityEnv
from leglab.deploy.export import export_onnx
from leglab.policies.gait_experts import GaitExperts
from leglab.policies.policy import LatentTap, load_policy
from leglab.policies.ppo_cfg import PPOCfg
from leglab.policies.train import Trainer


def two_gaits(num_envs: int = 16) -> EnvCfg:
    cfg = EnvCfg(num_envs=num_envs)
    cfg.commands.gaits = ("trot", "pace")
    return cfg


def test_each_row_goes_through_its_gaits_expert_alone():
    torch.manual_seed(0)
    experts = GaitExperts(6, 2, [8, 8], "elu", 3)
    h = torch.randn(40, 6)
    which = torch.arange(40) % 3
    x = torch.cat([h, torch.eye(3)[which]], -1)
    out = experts(x)
    for g in range(3):
        rows = which == g
        torch.testing.assert_close(out[rows], experts.experts[g](h[rows]))
    torch.testing.assert_close(out, experts.dense(x))
    # pace's loss moves pace's weights only
    experts.zero_grad()
    experts(x)[which == 1].square().sum().backward()
    grads = [
        sum(float(p.grad.abs().sum()) for p in e.parameters() if p.grad is not None) for e in experts.experts
    ]
    assert grads[1] > 0 and grads[0] == 0 and grads[2] == 0, grads


def test_a_gait_expert_policy_trains_saves_reloads_taps_and_exports(tmp_path):
    cfg = two_gaits()
    trainer = Trainer(cfg, PPOCfg.for_task(cfg, gait_experts=True, num_steps_per_env=8), tmp_path, quiet=True)
    gait = trainer.env.actor_obs.slice("gait")
    assert trainer.ppo.gait_slice == [gait.start, gait.stop]
    before = {k: v.clone() for k, v in trainer.runner.alg.actor.state_dict().items()}
    trainer.run(iterations=2)
    after = trainer.runner.alg.actor.state_dict()
    trot, pace = (trainer.env.gait_names.index(g) for g in ("trot", "pace"))
    moved = {
        g: any(not torch.equal(before[k], after[k]) for k in after if k.startswith(f"mlp.experts.{g}."))
        for g in range(gait.stop - gait.start)
    }
    assert moved[trot] and moved[pace], "both commanded gaits' experts learn"
    assert not any(m for g, m in moved.items() if g not in (trot, pace)), "an uncommanded gait's expert stays"
    assert trainer.latents.latest is not None and trainer.latents.latest.shape == (cfg.num_envs, 128)

    env = VelocityEnv(two_gaits(num_envs=4))
    policy = load_policy(tmp_path, env.get_observations(), env.num_actions)
    tap = LatentTap(4)
    tap.attach(policy.actor)
    obs = env.get_observations()
    with torch.inference_mode():
        a = policy.actor(obs).numpy()
    assert tap.latest.shape == (4, 128) and "expert" in tap.title
    path = export_onnx(policy.actor, env, tmp_path / "p.onnx", "inl", "model_1.pt", 1)
    sess = ort.InferenceSession(str(path))
    for row, action in zip(obs["actor"].numpy(), a, strict=True):  # the contract's batch is one robot
        assert np.abs(sess.run(None, {"obs": row[None]})[0][0] - action).max() < 1e-5


def test_gait_experts_need_two_gaits_and_an_mlp():
    with pytest.raises(ValueError, match="two gaits or more"):
        Train(gait_experts=True).ppo_cfg()
    with pytest.raises(ValueError, match="mlp or oracle"):
        PPOCfg(policy="lstm", gait_experts=True, gait_slice=[11, 17]).to_rsl_rl()
    assert Train(gaits=("trot", "pace"), gait_experts=True).ppo_cfg().gait_experts
