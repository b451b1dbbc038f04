"""HuWo (seed 002 §3.2): PPO with a physical-interaction world model in an asymmetric actor-critic.

The critic's Transformer-XL reads the privileged history s^H and gives h_t; a dynamics head predicts s_{t+1}
from h_t (eq. 1, 3). The actor's Transformer-XL reads the proprioceptive history [o, a_{t-1}]^H and gives
z_t, regressed onto h_t (eq. 2, 4). Each iteration runs PPO first (eq. 5, 6), then the world model's losses
over the same rollout with their own optimisers and rates (Table 1: 1e-6 each), as §3.2.5 orders them.

Eq. 3 is written for a categorical latent (Robine et al. 2023); ours is continuous, so we read it as:
- L_NLL: the Gaussian negative log-likelihood of the next normalised privileged observation;
- L_ent1: α1 × (log K − H(softmax h_t)) / log K, which is zero for a spread-out latent and grows as it
  collapses toward one-hot (the paper's stated intent for the term);
- L_ent2: α2 × the cross-entropy between softmax(s_{t+1}) and softmax(ŝ_{t+1}) over the state's dims.
"""

from __future__ import annotations

import math

import torch
import torch.nn as nn
import torch.nn.functional as F
from rsl_rl.algorithms import PPO

from .memory import MemoryModel

HELD_OUT = ("dynamics_mse", "constant_mse")
"""loss-dict entries measured once per rollout, on its held-out first mini-batch (not averaged)"""


class HuwoCritic(MemoryModel):
    """The critic's Transformer-XL, its value head, and the dynamics head p_ψ: h_t -> (mean, log std) of
    s_{t+1} in the critic's normalised observation units."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.dynamics = nn.Linear(self.latent_dim, 2 * self.obs_dim)

    def normalised(self, obs) -> torch.Tensor:
        return super(MemoryModel, self).get_latent(obs)  # MLPModel's: the groups concatenated and normalised


class HuwoPPO(PPO):
    """rsl_rl's PPO, then the dynamics model (`estimator`) and the latent regression (`regression`)."""

    def __init__(
        self,
        actor: MemoryModel,
        critic: HuwoCritic,
        storage,
        estimator: bool = True,
        regression: bool = True,
        estimator_lr: float = 1e-6,
        regression_lr: float = 1e-6,
        alpha1: float = 5.0,
        alpha2: float = 0.01,
        **ppo,
    ):
        super().__init__(actor, critic, storage, **ppo)
        self.estimator, self.regression = estimator, regression
        self.alpha1, self.alpha2 = alpha1, alpha2
        # the dynamics loss trains the critic's encoder and its head; the regression the actor's encoder
        self.estimator_optimizer = torch.optim.Adam(
            [*critic.encoder.parameters(), *critic.dynamics.parameters()], lr=estimator_lr
        )
        self.regression_optimizer = torch.optim.Adam(actor.encoder.parameters(), lr=regression_lr)

    def update(self) -> dict[str, float]:
        clear = self.storage.clear
        self.storage.clear = lambda: None  # PPO's update ends by clearing the rollout the world model reads
        try:
            losses = super().update()
        finally:
            self.storage.clear = clear
        if self.estimator or self.regression:
            losses |= self.world_model_update()
        self.storage.clear()
        return losses

    def world_model_update(self) -> dict[str, float]:
        sums: dict[str, float] = {}
        batches = self.storage.recurrent_mini_batch_generator(self.num_mini_batches, 1)
        for n, batch in enumerate(batches, start=1):
            masks = batch.masks  # (T, n) steps inside each trajectory
            h = self.critic.sequence_latent(batch.observations, batch.hidden_states[1])
            parts = {}
            if self.estimator:
                # this rollout is new to the model: its first mini-batch is held out so far
                parts |= self.dynamics_losses(h, batch.observations, masks, held_out=n == 1)
                self.estimator_optimizer.zero_grad()
                (parts["dynamics_nll"] + parts["latent_entropy"] + parts["state_cross_entropy"]).backward()
                nn.utils.clip_grad_norm_(self.critic.parameters(), self.max_grad_norm)
                self.estimator_optimizer.step()
            if self.regression:
                z = self.actor.sequence_latent(batch.observations, batch.hidden_states[0])
                parts["reconstruction"] = ((z - h.detach()) ** 2).mean(-1)[masks].mean()
                self.regression_optimizer.zero_grad()
                parts["reconstruction"].backward()
                nn.utils.clip_grad_norm_(self.actor.parameters(), self.max_grad_norm)
                self.regression_optimizer.step()
            for k, v in parts.items():
                if k in HELD_OUT:
                    sums[k] = v.item()
                else:
                    sums[k] = sums.get(k, 0.0) + (v.item() - sums.get(k, 0.0)) / n
        return sums

    def dynamics_losses(self, h: torch.Tensor, obs, masks: torch.Tensor, held_out: bool = False) -> dict:
        """Eq. 3 over the steps whose next step lies in the same trajectory. With `held_out` (steps the model
        has not trained on), also the head's squared error beside the best constant predictor's (the
        targets' own variance): what "the dynamics head learns" is measured by."""
        target = self.critic.normalised(obs)[1:].detach()
        pairs = masks[:-1] & masks[1:]
        mean, log_std = self.critic.dynamics(h[:-1]).chunk(2, dim=-1)
        log_std = log_std.clamp(-5.0, 2.0)
        nll = 0.5 * ((target - mean) / log_std.exp()) ** 2 + log_std + 0.5 * math.log(2 * math.pi)
        k = h.shape[-1]
        p = F.softmax(h, dim=-1)
        entropy = -(p * F.log_softmax(h, dim=-1)).sum(-1)
        cross = -(F.softmax(target, -1) * F.log_softmax(mean, -1)).sum(-1)
        out = {
            "dynamics_nll": nll.mean(-1)[pairs].mean(),
            "latent_entropy": self.alpha1 * ((math.log(k) - entropy) / math.log(k))[masks].mean(),
            "state_cross_entropy": self.alpha2 * cross[pairs].mean(),
        }
        if held_out:
            t = target[pairs]
            out["dynamics_mse"] = ((mean.detach()[pairs] - t) ** 2).mean()
            out["constant_mse"] = t.var(dim=0).mean()
        return out

    def save(self) -> dict:
        d = super().save()
        d["estimator_optimizer_state_dict"] = self.estimator_optimizer.state_dict()
        d["regression_optimizer_state_dict"] = self.regression_optimizer.state_dict()
        return d

    def load(self, loaded_dict: dict, load_cfg: dict | None, strict: bool) -> bool:
        resumed = super().load(loaded_dict, load_cfg, strict)
        if (
            load_cfg is None or load_cfg.get("optimizer")
        ) and "estimator_optimizer_state_dict" in loaded_dict:
            self.estimator_optimizer.load_state_dict(loaded_dict["estimator_optimizer_state_dict"])
            self.regression_optimizer.load_state_dict(loaded_dict["regression_optimizer_state_dict"])
        return resumed
