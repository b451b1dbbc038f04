"""PPO on a few CPU cores: torch's threads in an iteration, rsl_rl's optimizer on the multi-tensor path, and
leaner paths through rsl_rl's PPO for the plain feedforward case (the critic once per rollout, each field
gathered once per update). Every one learns the same bits as rsl_rl as it comes (tests/test_cpu_speed.py).

MuJoCo's batch steps the worlds on every core, and the rollout's forwards are small (one row per world). On two
torch threads each of their ops wakes torch's second OpenMP worker (leglab sets OMP_WAIT_POLICY=PASSIVE) on a
core the physics wants. Measured on 2 cores (reports/inl_vs_iml/NOTES.md, "The PPO loop"), one trainer
switching every iteration collected 12,288 steps in 0.52 s on one thread against 0.68 s on two, and separate
runs of 20 iterations gave 0.62-0.65 s an iteration against 0.78-0.87 s; `leglab train`, alternated with and
without it, 19.3k vs 17.4k and 21.3k vs 19.8k steps/s (one earlier three-minute set of such runs showed no gain,
and the bench's `train_ratio` moved within its noise). The update has no physics beside it
and minibatches large enough to share, so it keeps every thread. A forward's rows do not depend on the thread
count: the run's parameters come out bit for bit the same.

With the critic deferred and the gathers cut, `leglab bench --json` alternated with the commit before, four
pairs (limits 17.7-21.1k): `train_ratio` median 0.596 before, 0.663 after (NOTES.md as above).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator

import torch
from rsl_rl.algorithms import PPO
from rsl_rl.models import MLPModel
from rsl_rl.storage import RolloutStorage

ROLLOUT_THREADS = 1
"""torch threads while the worlds step and the policy acts"""


FULL_THREAD_STAGES = ("compute_returns", "update")
"""the parts of an iteration with no physics beside them: they run on every thread"""


@contextlib.contextmanager
def wrapped(obj, wrappers: dict[str, Callable[[Callable], Callable]]) -> Iterator[None]:
    """Within this block each method `name` of `obj` is `wrap(the method)`. On exit what was there comes back:
    an instance attribute someone set before (the bench's FLOP counter, the deferred critic), or the class's."""
    own = {name: vars(obj)[name] for name in wrappers if name in vars(obj)}
    for name, wrap in wrappers.items():
        setattr(obj, name, wrap(getattr(obj, name)))
    try:
        yield
    finally:
        for name in wrappers:
            if name in own:
                setattr(obj, name, own[name])
            else:
                delattr(obj, name)


@contextlib.contextmanager
def rollout_threads(alg) -> Iterator[None]:
    """Within this block torch runs on `ROLLOUT_THREADS`, except inside `FULL_THREAD_STAGES`, which get the
    threads torch had on entry. Both are put back on exit, also when training raises."""
    full = torch.get_num_threads()

    def on_all_threads(stage):
        def run(*args, **kwargs):
            torch.set_num_threads(full)
            try:
                return stage(*args, **kwargs)
            finally:
                torch.set_num_threads(ROLLOUT_THREADS)

        return run

    with wrapped(alg, dict.fromkeys(FULL_THREAD_STAGES, on_all_threads)):
        torch.set_num_threads(ROLLOUT_THREADS)
        try:
            yield
        finally:
            torch.set_num_threads(full)


def foreach_adam(alg) -> None:
    """Rebuild rsl_rl's Adam (`alg.optimizer`) on torch's multi-tensor path, which torch takes by default only
    on a GPU: the same arithmetic bit for bit (a run's parameters come out equal), one op per step over all
    parameter tensors instead of a dozen per tensor. For the trot's 3 × 64 networks a step took 1.4 ms, and
    0.96 ms this way; an iteration takes 16. (torch's fused Adam took 0.4 ms, but rounds differently, and a
    seed's run then learns along another path.) Call it before a checkpoint's optimizer state loads."""
    opt = getattr(alg, "optimizer", None)
    if type(opt) is not torch.optim.Adam or opt.defaults.get("foreach"):
        return
    keep = {
        k: v for k, v in opt.defaults.items() if k not in ("foreach", "fused", "differentiable", "capturable")
    }
    alg.optimizer = torch.optim.Adam(
        [{"params": g["params"]} for g in opt.param_groups], **keep, foreach=True
    )


def plain_ppo(alg) -> bool:
    """rsl_rl's own PPO on feedforward models with no RND or symmetry loss, storing a reinforcement rollout:
    the case the lean paths below are written against (rsl_rl 5.5's PPO.act, process_env_step, update)."""
    st = getattr(alg, "storage", None)
    if type(alg) is not PPO or alg.rnd or alg.symmetry or st is None or st.training_type != "rl":
        return False
    return not (alg.actor.is_recurrent or alg.critic.is_recurrent)


def gather_once(alg) -> None:
    """Give rsl_rl's storage a minibatch generator that gathers each field once per update instead of once per
    minibatch and epoch, and only the observation groups the actor and critic read.

    rsl_rl draws one permutation per update and walks it in every epoch, so epoch 2's minibatch i holds the
    same rows as epoch 1's: the batches here are slices of the permuted storage, element for element what
    rsl_rl yields. Only plain PPO on feedforward models takes it (no RND, no symmetry, no recurrence)."""
    if not plain_ppo(alg):
        return
    st = alg.storage
    groups = list(dict.fromkeys([*alg.actor.obs_groups, *alg.critic.obs_groups]))

    def mini_batch_generator(num_mini_batches: int, num_epochs: int = 8):
        if alg.rnd or alg.symmetry:  # an auxiliary loss put in after construction (behaviour cloning)
            yield from RolloutStorage.mini_batch_generator(st, num_mini_batches, num_epochs)
            return
        size = st.num_envs * st.num_transitions_per_env // num_mini_batches
        idx = torch.randperm(num_mini_batches * size, requires_grad=False, device=st.device)
        obs = st.observations.select(*groups).flatten(0, 1)[idx]
        fields = [
            t.flatten(0, 1)[idx]
            for t in (st.actions, st.values, st.advantages, st.returns, st.actions_log_prob)
        ]
        dist = tuple(p.flatten(0, 1)[idx] for p in st.distribution_params)
        for _ in range(num_epochs):
            for i in range(num_mini_batches):
                s = slice(i * size, (i + 1) * size)
                actions, values, advantages, returns, log_prob = (f[s] for f in fields)
                yield RolloutStorage.Batch(
                    observations=obs[s],
                    actions=actions,
                    values=values,
                    advantages=advantages,
                    returns=returns,
                    old_actions_log_prob=log_prob,
                    old_distribution_params=tuple(p[s] for p in dist),
                )

    st.mini_batch_generator = mini_batch_generator


class OneGroupMLPModel(MLPModel):
    """rsl_rl's MLPModel on one observation group, read without the copy that `torch.cat` of one tensor makes"""

    def get_latent(self, obs, masks=None, hidden_state=None):
        return self.obs_normalizer(obs[self.obs_groups[0]])


def single_group_latents(alg) -> None:
    """An MLP model that reads one observation group normalizes it as it is, without rsl_rl's one-tensor
    `torch.cat` copy in front: (x - mean) / (std + eps) on the same numbers."""
    for model in (getattr(alg, "actor", None), getattr(alg, "critic", None)):
        if type(model) is MLPModel and len(model.obs_groups) == 1:
            model.__class__ = OneGroupMLPModel


def deferred_values(alg) -> None:
    """Evaluate the critic once over the whole rollout, in `compute_returns`, instead of at every step in
    `act`: one forward of steps × worlds rows on every thread instead of one of `worlds` rows per step on the
    rollout's one thread (24 × 512 rows of the trot's critic: 23-25 ms against 11-13 ms).

    The critic's parameters and normalizer do not change during a rollout, and a row's value does not depend
    on how many rows share the forward or on the thread count (tests/test_cpu_speed.py), so the values are the
    ones rsl_rl computes. Its time-out bootstrap (reward += gamma × value × time_out) is applied to the stored
    rewards then, with the same arithmetic."""
    if not plain_ppo(alg):
        return
    st, t = alg.storage, alg.transition
    steps, n = st.num_transitions_per_env, st.num_envs
    time_outs = torch.zeros(steps, n, 1)
    no_values = torch.zeros(n, 1)
    returns = alg.compute_returns

    def act(obs):
        t.hidden_states = (None, None)  # feedforward models
        t.actions = alg.actor(obs, stochastic_output=True).detach()
        t.values = no_values  # filled in by compute_returns
        t.actions_log_prob = alg.actor.get_output_log_prob(t.actions).detach()
        t.distribution_params = tuple(p.detach() for p in alg.actor.output_distribution_params)
        t.observations = obs
        return t.actions

    def process_env_step(obs, rewards, dones, extras):
        t.rewards, t.dones = rewards.clone(), dones
        time_outs[st.step] = extras["time_outs"].view(-1, 1) if "time_outs" in extras else 0.0
        st.add_transition(t)
        t.clear()

    def compute_returns(obs):
        values = alg.critic(st.observations.flatten(0, 1)).detach().view(steps, n, 1)
        st.values.copy_(values)
        st.rewards += alg.gamma * (values * time_outs)
        return returns(obs)

    alg.act, alg.process_env_step, alg.compute_returns = act, process_env_step, compute_returns
