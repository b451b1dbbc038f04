"""One MLP per gait inside one gait-conditioned policy (`PPOCfg.gait_experts`).

A five-gait policy that shares every weight lets the gaits pull on each other: pace walks alone (its target
met by 3.69 M env steps) and beside trot, but stands once step, bound and pronk share the network
(reports/gaits/NOTES.md, "Pace stands only in company"). Here the observation's gait one-hot picks the expert
that acts, so a gait's gradient reaches only its own weights, while the model stays one rsl_rl actor (and one
critic) with one input and one output, exported and deployed as any MLP.

The gait observation moves from the old gait's one-hot to the new one's with the phase offsets over
`ActionCfg.gait_change_cycles` (core.gaits.GaitBlend.weights), so over a change the old expert hands over to
the new one as the legs move: measured, an instant handover (the gate on the commanded gait alone) let only
20 % of the worlds survive a change every 2 s (reports/gaits/NOTES.md).
"""

from __future__ import annotations

import torch
import torch.nn as nn
from rsl_rl.models import MLPModel
from rsl_rl.models.mlp_model import _OnnxMLPModel, _TorchMLPModel
from rsl_rl.modules import MLP


class GaitExperts(nn.Module):
    """`num_gaits` MLPs over the same input; each row's output is its gate's weighted sum of their outputs
    (the gate: the input's last `num_gaits` columns, the gait observation, a one-hot outside a change).
    `latent` sees the same weighted sum of their last hidden layers (the lab's latent-neuron plot taps it)."""

    def __init__(self, input_dim: int, output_dim: int, hidden_dims, activation: str, num_gaits: int):
        super().__init__()
        self.num_gaits, self.output_dim, self.width = num_gaits, output_dim, list(hidden_dims)[-1]
        self.experts = nn.ModuleList(
            MLP(input_dim, output_dim, hidden_dims, activation) for _ in range(num_gaits)
        )
        self.latent = nn.Identity()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Each row through the experts its gate weighs only (one, or two over a gait change): about the cost
        of one MLP, not of `num_gaits`."""
        h, gate = x[..., : -self.num_gaits], x[..., -self.num_gaits :]
        lead = h.shape[:-1]
        h, gate = h.reshape(-1, h.shape[-1]), gate.reshape(-1, self.num_gaits)
        out = h.new_zeros(h.shape[0], self.output_dim)
        latent = h.new_zeros(h.shape[0], self.width)
        for g, e in enumerate(self.experts):
            rows = torch.nonzero(gate[:, g] > 0).squeeze(-1)
            if rows.numel() == 0:
                continue
            z = h.index_select(0, rows)
            for layer in list(e)[:-1]:
                z = layer(z)
            w = gate.index_select(0, rows)[:, g : g + 1]
            out, latent = out.index_add(0, rows, e[-1](z) * w), latent.index_add(0, rows, z * w)
        self.latent(latent)
        return out.reshape(*lead, -1)

    def dense(self, x: torch.Tensor) -> torch.Tensor:
        """The same outputs as every expert on every row, weighted by the gate: the form an ONNX graph takes."""
        h, gate = x[..., : -self.num_gaits], x[..., -self.num_gaits :]
        return sum(e(h) * gate[..., i : i + 1] for i, e in enumerate(self.experts))


class GaitExpertModel(MLPModel):
    """rsl_rl's MLP model with `GaitExperts` as its MLP. `gait_slice` (start, stop) are the gait one-hot's
    columns in this model's concatenated observation (the actor's and the critic's both begin with the actor
    terms); the gate reads them raw, before normalisation."""

    def __init__(
        self,
        obs,
        obs_groups,
        obs_set,
        output_dim,
        hidden_dims=(128, 128, 128),
        activation: str = "elu",
        obs_normalization: bool = False,
        distribution_cfg: dict | None = None,
        gait_slice: tuple[int, int] | list[int] = (0, 0),
    ):
        super().__init__(obs, obs_groups, obs_set, output_dim, hidden_dims, activation, obs_normalization,
                         distribution_cfg)  # fmt: skip
        start, stop = int(gait_slice[0]), int(gait_slice[1])
        if not (0 <= start and stop - start >= 2 and stop <= self.obs_dim):
            raise ValueError(
                f"gait experts need the gait one-hot's columns (two gaits or more) inside the {self.obs_dim} "
                f"observation columns; got {start}:{stop}"
            )
        self.gait_slice = (start, stop)
        out_dim = self.mlp[-1].out_features
        self.mlp = GaitExperts(self.obs_dim, out_dim, hidden_dims, activation, stop - start)
        if self.distribution is not None:
            for e in self.mlp.experts:
                self.distribution.init_mlp_weights(e)

    def get_latent(self, obs, masks=None, hidden_state=None) -> torch.Tensor:
        raw = torch.cat([obs[g] for g in self.obs_groups], dim=-1)
        return torch.cat([self.obs_normalizer(raw), raw[..., slice(*self.gait_slice)]], dim=-1)

    def as_onnx(self, verbose: bool) -> nn.Module:
        return _OnnxGaitExperts(self, verbose)

    def as_jit(self) -> nn.Module:
        return _JitGaitExperts(self)


class _GatedExport:
    """The exported forward: the raw gait columns beside the normalised observation, every expert weighted
    by the gate (`GaitExperts.dense`, a graph without data-dependent row selection)."""

    def _gated(self, model: GaitExpertModel) -> None:
        self.start, self.stop = model.gait_slice

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        gate = x[:, self.start : self.stop]
        return self.deterministic_output(self.mlp.dense(torch.cat([self.obs_normalizer(x), gate], dim=-1)))


class _OnnxGaitExperts(_GatedExport, _OnnxMLPModel):
    def __init__(self, model: GaitExpertModel, verbose: bool):
        super().__init__(model, verbose)
        self._gated(model)


class _JitGaitExperts(_GatedExport, _TorchMLPModel):
    def __init__(self, model: GaitExpertModel):
        super().__init__(model)
        self._gated(model)
