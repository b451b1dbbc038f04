"""PPO on a few CPU cores: rsl_rl's optimizer on torch's multi-tensor path."""

from __future__ import annotations

import torch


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
