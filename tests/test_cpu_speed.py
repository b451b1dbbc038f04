"""The PPO loop's CPU settings (issue 19): a one-thread rollout beside the physics, an update on every thread,
and rsl_rl's Adam rebuilt on torch's multi-tensor path; all bit for bit the same learning."""

import pytest
import torch

from leglab.core.config import EnvCfg
from leglab.policies import cpu
from leglab.policies.cpu import ROLLOUT_THREADS, foreach_adam
from leglab.policies.ppo_cfg import PPOCfg
from leglab.policies.train import Trainer


def tiny_trainer(path) -> Trainer:
    cfg = EnvCfg(num_envs=8)
    return Trainer(cfg, PPOCfg.for_task(cfg, num_steps_per_env=4), path, quiet=True)


def test_the_rollout_runs_on_one_thread_and_the_update_on_all_of_them(tmp_path):
    full = torch.get_num_threads()
    tr = tiny_trainer(tmp_path / "run")
    alg, seen = tr.runner.alg, {"act": set(), "update": set()}
    act, update = alg.act, alg.update

    def counted(name, fn):
        def run(*args, **kwargs):
            seen[name].add(torch.get_num_threads())
            return fn(*args, **kwargs)

        return run

    alg.act, alg.update = counted("act", act), counted("update", update)
    wrapped = alg.update
    tr.run(iterations=2)
    assert seen == {"act": {ROLLOUT_THREADS}, "update": {full}}
    assert torch.get_num_threads() == full  # what the process had, back after training

    def fail(stats):
        raise RuntimeError("a listener failed")

    tr.listeners.append(fail)
    with pytest.raises(RuntimeError, match="a listener failed"):
        tr.run(iterations=1)
    assert torch.get_num_threads() == full, "a failed run left torch on one thread"
    assert alg.update is wrapped, "a failed run left its thread switch on the update"


@pytest.mark.skipif(torch.get_num_threads() < 2, reason="one torch thread: nothing to compare")
def test_a_one_thread_rollout_learns_the_same_bits_as_a_rollout_on_every_thread(tmp_path, monkeypatch):
    # 512 worlds: forwards big enough that torch splits them across its threads
    cfg = EnvCfg(num_envs=512)
    params = []
    for threads in (ROLLOUT_THREADS, torch.get_num_threads()):
        monkeypatch.setattr(cpu, "ROLLOUT_THREADS", threads)
        tr = Trainer(cfg, PPOCfg.for_task(cfg, num_steps_per_env=4), tmp_path / f"t{threads}", quiet=True)
        tr.run(iterations=2)
        params.append(torch.cat([p.detach().flatten() for p in tr.runner.alg.actor.parameters()]))
    assert torch.equal(params[0], params[1]), (params[0] - params[1]).abs().max()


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


def test_gathering_once_yields_rsl_rls_minibatches_and_the_models_read_one_group_without_a_copy(tmp_path):
    from rsl_rl.storage import RolloutStorage

    tr = tiny_trainer(tmp_path / "run")
    tr.run(iterations=1)
    alg, st = tr.runner.alg, tr.runner.alg.storage
    assert "mini_batch_generator" in vars(st)  # ours, not the class's
    assert type(alg.actor) is cpu.OneGroupMLPModel and type(alg.critic) is cpu.OneGroupMLPModel
    torch.manual_seed(3)
    ours = list(st.mini_batch_generator(4, 2))
    torch.manual_seed(3)
    theirs = list(RolloutStorage.mini_batch_generator(st, 4, 2))
    assert len(ours) == len(theirs) == 8
    read = set(alg.actor.obs_groups) | set(alg.critic.obs_groups)
    for a, b in zip(ours, theirs, strict=True):
        assert set(a.observations.keys()) == read  # the privileged group, read by neither, is not gathered
        for g in read:
            assert torch.equal(a.observations[g], b.observations[g])
        for f in ("actions", "values", "advantages", "returns", "old_actions_log_prob"):
            assert torch.equal(getattr(a, f), getattr(b, f)), f
        pairs = zip(a.old_distribution_params, b.old_distribution_params, strict=True)
        assert all(torch.equal(p, q) for p, q in pairs)
    assert not torch.equal(ours[0].actions, ours[1].actions)  # minibatches differ: a real shuffle
    obs = ours[0].observations
    cat = alg.actor.obs_normalizer(torch.cat([obs[g] for g in alg.actor.obs_groups], dim=-1))
    assert torch.equal(alg.actor.get_latent(obs), cat)


def test_the_lean_loop_learns_the_same_bits_as_rsl_rls_own(tmp_path, monkeypatch):
    """Gathering once, one-group latents and the critic deferred to the end of the rollout, against rsl_rl's
    PPO as it comes, with episodes short enough that time-outs (whose rewards bootstrap on the values) occur."""
    import leglab.policies.train as train

    cfg = EnvCfg(num_envs=8, episode_s=0.1)  # 5 steps an episode: time-outs in every rollout
    runs = []
    for lean in (True, False):
        if not lean:
            for name in ("gather_once", "single_group_latents", "deferred_values"):
                monkeypatch.setattr(train, name, lambda alg: None)
        tr = Trainer(cfg, PPOCfg.for_task(cfg, num_steps_per_env=8), tmp_path / f"lean{lean}", quiet=True)
        assert ("act" in vars(tr.runner.alg)) == lean
        tr.run(iterations=3)
        st = tr.runner.alg.storage
        nets = [
            torch.cat([p.detach().flatten() for p in m.parameters()])
            for m in (tr.runner.alg.actor, tr.runner.alg.critic)
        ]
        runs.append((nets, st.values.clone(), st.rewards.clone(), st.returns.clone()))
    (nets, values, rewards, returns), (nets0, values0, rewards0, returns0) = runs
    assert bool(values.abs().sum() > 0)  # the stored values are the critic's, not the placeholder
    for a, b in zip([*nets, values, rewards, returns], [*nets0, values0, rewards0, returns0], strict=True):
        assert torch.equal(a, b), (a - b).abs().max()
