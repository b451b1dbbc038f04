"""Behaviour cloning as an auxiliary loss inside rsl_rl's PPO update (seed 001: "BC + PPO").

rsl_rl's PPO adds one auxiliary loss per mini-batch through its symmetry extension: it calls
`augment_batch` and `compute_loss(actor, batch, n)` and adds `mirror_loss_coeff × loss` when
`use_mirror_loss` is set. `BehaviourCloning` fills that slot with ‖μ(o) − a_demo(o)‖², so the clone and
the policy gradient share every gradient step, as a joint BC + PPO objective. rsl_rl logs it as
`Loss/symmetry`; our progress file calls it `bc`.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from tensordict import TensorDict


class BehaviourCloning:
    use_data_augmentation = False

    def __init__(self, demo: Callable[[torch.Tensor], torch.Tensor], strength: float):
        self.demo = demo
        """actor observations (B, obs) → demonstrated actions (B, actions)"""
        self.strength = strength

    @property
    def use_mirror_loss(self) -> bool:
        return self.strength > 0.0

    @property
    def mirror_loss_coeff(self) -> float:
        return self.strength

    def augment_batch(self, batch, original_batch_size: int) -> None:
        pass  # cloning needs no extra samples

    def loss(self, actor: torch.nn.Module, obs: TensorDict) -> torch.Tensor:
        target = self.demo(obs["actor"])
        return torch.nn.functional.mse_loss(actor(obs), target)

    def compute_loss(self, actor: torch.nn.Module, batch, original_batch_size: int) -> torch.Tensor:
        loss = self.loss(actor, batch.observations[:original_batch_size])
        return loss if self.use_mirror_loss else loss.detach()


def install(alg, bc: BehaviourCloning | None) -> None:
    """Put `bc` into PPO's auxiliary-loss slot (None removes it)."""
    if bc is not None and (alg.actor.is_recurrent or alg.critic.is_recurrent):
        raise ValueError("behaviour cloning supports feed-forward policies only")
    alg.symmetry = bc
