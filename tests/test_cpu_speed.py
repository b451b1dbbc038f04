"""The PPO loop's CPU settings (issue 19): rsl_rl's Adam rebuilt on torch's multi-tensor path, bit for bit the
same."""

import torch

from leglab.core.config import EnvCfg
from leglab.policies.cpu import foreach_adam
from leglab.policies.ppo_cfg import PPOCfg
from leglab.policies.train import Trainer


def tiny_trainer(path) -> Trainer:
    cfg = EnvCfg(num_envs=8)
    return Trainer(cfg, PPOCfg.for_task(cfg, num_steps_per_env=4), path, quiet=True)


def test_the_multi_tensor_adam_takes_bit_identical_steps_and_a_resumed_run_keeps_its_state(tmp_path):
    tr = tiny_trainer(tmp_path / "run")
    opt = tr.runner.alg.optimizer
    assert opt.defaults["foreach"] is True and opt.defaults["lr"] == tr.ppo.learning_rate
    # the same arithmetic: rebuilt and rsl_rl's plain Adam move the same parameters to the same bits
    ps = [torch.nn.Parameter(torch.randn(64, 48)), torch.nn.Parameter(torch.randn(12))]
    qs = [torch.nn.Parameter(p.detach().clone()) for p in ps]
    start = ps[0].detach().clone()
    plain = torch.optim.Adam(ps, lr=1e-3)

    class Alg:
        optimizer = torch.optim.Adam(qs, lr=1e-3)

    alg = Alg()
    foreach_adam(alg)
    assert alg.optimizer.defaults["foreach"] is True and alg.optimizer.defaults["lr"] == 1e-3
    gen = torch.Generator().manual_seed(0)
    for _ in range(20):
        for p, q in zip(ps, qs, strict=True):
            p.grad = torch.randn(p.shape, generator=gen)
            q.grad = p.grad.clone()
        plain.step()
        alg.optimizer.step()
    assert (ps[0] - start).abs().max() > 1e-2  # 20 steps of 1e-3 did move them
    for p, q in zip(ps, qs, strict=True):
        assert torch.equal(p, q), (p - q).abs().max()
    tr.run(iterations=2)
    steps = tr.runner.alg.optimizer.state_dict()["state"][0]["step"]
    resumed = Trainer(tr.env_cfg, tr.ppo, tmp_path / "run", resume=True, quiet=True)
    assert resumed.runner.alg.optimizer.defaults["foreach"] is True
    assert resumed.runner.alg.optimizer.state_dict()["state"][0]["step"] == steps > 0
