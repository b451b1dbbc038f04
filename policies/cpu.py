"""PPO on a few CPU cores: torch's threads in an iteration, and rsl_rl's optimizer on the multi-tensor path.

MuJoCo's batch steps the worlds on every core, and the rollout's forwards are small (one row per world). On two
torch threads each of their ops wakes torch's second OpenMP worker (leglab sets OMP_WAIT_POLICY=PASSIVE) on a
core the physics wants. Measured on 2 cores (reports/inl_vs_iml/NOTES.md, "The PPO loop"), one trainer
switching every iteration collected 12,288 steps in 0.52 s on one thread against 0.68 s on two, and separate
runs of 20 iterations gave 0.62-0.65 s an iteration against 0.78-0.87 s; `leglab train`, alternated with and
without it, 19.3k vs 17.4k and 21.3k vs 19.8k steps/s (one earlier three-minute set of such runs showed no gain,
and the bench's `train_ratio` moved within its noise). The update has no physics beside it
and minibatches large enough to share, so it keeps every thread. A forward's rows do not depend on the thread
count: the run's parameters come out bit for bit the same (tests/test_cpu_speed.py).
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

import torch

ROLLOUT_THREADS = 1
"""torch threads while the worlds step and the policy acts"""


@contextlib.contextmanager
def rollout_threads(alg) -> Iterator[None]:
    """Within this block torch runs on `ROLLOUT_THREADS`, except inside `alg.update`, which gets the threads
    torch had on entry. Both are put back on exit, also when training raises."""
    full = torch.get_num_threads()
    own = "update" in vars(alg)  # already wrapped by someone (the bench's FLOP counter): put theirs back
    update = alg.update

    def update_on_all_threads(*args, **kwargs):
        torch.set_num_threads(full)
        try:
            return update(*args, **kwargs)
        finally:
            torch.set_num_threads(ROLLOUT_THREADS)

    alg.update = update_on_all_threads
    torch.set_num_threads(ROLLOUT_THREADS)
    try:
        yield
    finally:
        if own:
            alg.update = update
        else:
            del alg.update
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
