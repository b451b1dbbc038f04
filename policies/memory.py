"""Policies with memory as rsl_rl models: a windowed (BERT-like) encoder and HuWo's Transformer-XL.

Both are rsl_rl "recurrent" models, so rsl_rl's own machinery carries their memory: the rollout stores each
world's memory before every step, PPO's recurrent mini-batches cut the rollout into trajectories at episode
ends and start each from the memory stored at its first step, and `reset(dones)` blanks a finished world's
memory. A trajectory never crosses an episode end, so a mini-batch never mixes two episodes' memory.

The memory is two tensors shaped as rsl_rl stores hidden states, (slots, worlds, width):
- `memory`: the window's last observations (window), or every block's last inputs side by side in one slot
  (Transformer-XL: (1, worlds, blocks × memory × width), so a step reads it without a transpose);
- `filled`: how many of those slots hold this episode's steps (0 right after a reset), so blank slots are
  masked out of attention rather than read as zeros.
"""

from __future__ import annotations

import copy

import torch
import torch.nn as nn
import torch.nn.functional as F
from rsl_rl.models import MLPModel
from rsl_rl.utils import unpad_trajectories

Memory = tuple[torch.Tensor, torch.Tensor]


class XLBlock(nn.Module):
    """A pre-norm Transformer block whose queries (this segment) attend to its memory and itself (Dai 2019).
    Positions enter as a learned bias per head and distance, so a step reads the same in a rollout (one
    query) as inside a trajectory (many). `attn` holds torch's projections; the attention itself is torch's
    `scaled_dot_product_attention`, called here so that a rollout can pass the memory's keys and values
    from its cache instead of projecting them again at every step."""

    def __init__(self, dim: int, heads: int, memory: int):
        super().__init__()
        self.heads = heads
        self.norm1, self.norm2 = nn.LayerNorm(dim), nn.LayerNorm(dim)
        self.attn = nn.MultiheadAttention(dim, heads, batch_first=True)
        self.ff = nn.Sequential(nn.Linear(dim, 2 * dim), nn.GELU(), nn.Linear(2 * dim, dim))
        self.distance_bias = nn.Parameter(torch.zeros(heads, memory + 1))

    def keys_values(self, tokens: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The keys and values (n, S, d) of this block's inputs `tokens` (n, S, d)."""
        d = tokens.shape[-1]
        kv = F.linear(self.norm1(tokens), self.attn.in_proj_weight[d:], self.attn.in_proj_bias[d:])
        return kv[..., :d], kv[..., d:]

    def forward(self, x, k, v, allowed, dist) -> torch.Tensor:
        """x (n, T, d) this block's inputs; k, v (n, M+T, d) the keys and values of its M memory slots, then
        of x; allowed (n, T, M+T) which keys each query may read; dist (T, M+T) query-key distances [steps]."""
        d, h = x.shape[-1], self.heads
        q = F.linear(self.norm1(x), self.attn.in_proj_weight[:d], self.attn.in_proj_bias[:d])
        bias = self.distance_bias[:, dist.clamp(0, self.distance_bias.shape[1] - 1)]  # (h, T, M+T)
        mask = torch.where(allowed[:, None], bias[None], torch.tensor(float("-inf")))  # (n, h, T, M+T)
        heads = [t.unflatten(-1, (h, d // h)).transpose(1, 2) for t in (q, k, v)]  # (n, h, ·, d/h)
        a = F.scaled_dot_product_attention(*heads, attn_mask=mask)
        x = x + self.attn.out_proj(a.transpose(1, 2).flatten(2))
        return x + self.ff(self.norm2(x))


class TransformerXL(nn.Module):
    """Causal Transformer-XL over a world's steps: each step reads its own and the `memory` steps before it
    (of this episode), block by block. The rollout carries every block's last `memory` inputs; training
    recomputes those inside a trajectory and starts from the stored ones, as Transformer-XL reuses the
    previous segment's hidden states without gradients."""

    def __init__(self, in_dim: int, dim: int, blocks: int, heads: int, memory: int):
        super().__init__()
        self.dim, self.memory, self.num_blocks = dim, memory, blocks
        self.embed = nn.Linear(in_dim, dim)
        self.blocks = nn.ModuleList(XLBlock(dim, heads, memory) for _ in range(blocks))
        self.out_norm = nn.LayerNorm(dim)

    def blank(self, n: int) -> Memory:
        # one slot of every world's memory, all blocks side by side: a free view as (n, blocks, M, d)
        return torch.zeros(1, n, self.num_blocks * self.memory * self.dim), torch.zeros(1, n, 1)

    def forward(self, x: torch.Tensor, state: Memory, cache: list | None = None):
        """x (T, n, in_dim) one trajectory per column, starting right after `state`; returns the latents
        (T, n, dim) and the memory after the last step.

        `cache`, a list, carries each block's keys and values of the memory slots between calls, so a rollout
        projects only its new step's: [] computes them from `state`; the list is updated in place. Its keys
        are exact while the parameters stay as they were when the cache was filled (see MemoryModel)."""
        mem, filled = state
        T, n, M = x.shape[0], x.shape[1], self.memory
        mem = mem.reshape(n, self.num_blocks, M, self.dim)
        f = filled.reshape(n, 1, 1)
        q = torch.arange(T).reshape(T, 1)
        k = torch.arange(M + T).reshape(1, M + T) - M  # key times: memory at -M..-1, this segment at 0..T-1
        dist = q - k
        slot_ok = k >= -f  # this segment's steps, and the `filled` memory slots that hold this episode's
        allowed = (dist >= 0) & (dist <= M) & slot_ok  # (n, T, M+T)
        h = self.embed(x.transpose(0, 1))
        cached = cache is not None and len(cache) == self.num_blocks
        new, kvs = [], []
        for i, block in enumerate(self.blocks):
            # the block's last M inputs: the newest of its memory, then this segment's steps
            new.append(torch.cat([mem[:, i, T:], h[:, -M:]], 1) if T < M else h[:, -M:])
            if cached:
                ks, vs = block.keys_values(h)
                ks, vs = torch.cat([cache[i][0], ks], 1), torch.cat([cache[i][1], vs], 1)
            else:
                ks, vs = block.keys_values(torch.cat([mem[:, i], h], dim=1))
            kvs.append((ks[:, -M:], vs[:, -M:]))
            h = block(h, ks, vs, allowed, dist)
        if cache is not None:
            cache[:] = kvs
        new_mem = torch.stack(new, 1).reshape(1, n, self.num_blocks * M * self.dim)
        new_filled = (filled + T).clamp(max=M)
        return self.out_norm(h).transpose(0, 1), (new_mem, new_filled)


class WindowEncoder(nn.Module):
    """A BERT-like encoder over the last `window` observations (Humanplus' baseline in seed 002): full
    attention inside the window, nothing remembered beyond it; the latent is the current step's token."""

    def __init__(self, in_dim: int, dim: int, blocks: int, heads: int, window: int):
        super().__init__()
        self.in_dim, self.memory = in_dim, window - 1
        self.embed = nn.Linear(in_dim, dim)
        self.position = nn.Parameter(torch.zeros(window, dim))
        layer = nn.TransformerEncoderLayer(
            dim, heads, 2 * dim, dropout=0.0, batch_first=True, norm_first=True
        )
        self.encoder = nn.TransformerEncoder(layer, blocks, enable_nested_tensor=False)
        self.out_norm = nn.LayerNorm(dim)

    def blank(self, n: int) -> Memory:
        return torch.zeros(self.memory, n, self.in_dim), torch.zeros(1, n, 1)

    def forward(self, x: torch.Tensor, state: Memory) -> tuple[torch.Tensor, Memory]:
        """x (T, n, in_dim) normalised observations; the memory holds the `window - 1` before them."""
        mem, filled = state
        T, n, W = x.shape[0], x.shape[1], self.memory + 1
        seq = torch.cat([mem, x], dim=0)  # (W-1+T, n, in)
        windows = seq.unfold(0, W, 1)  # (T, n, in, W)
        windows = windows.permute(1, 0, 3, 2).reshape(n * T, W, self.in_dim)
        # slot j of step t's window is step t + j - (W-1); memory steps count only if filled
        age = torch.arange(T).reshape(1, T, 1) + torch.arange(W).reshape(1, 1, W) - self.memory
        blank = age < -filled.reshape(n, 1, 1)
        z = self.encoder(self.embed(windows) + self.position, src_key_padding_mask=blank.reshape(n * T, W))
        z = self.out_norm(z[:, -1]).reshape(n, T, -1).transpose(0, 1)
        new_filled = (filled + T).clamp(max=self.memory)
        return z, (seq[-self.memory :], new_filled)


class MemoryModel(MLPModel):
    """An rsl_rl model whose latent is a memory encoder's (`TransformerXL` or `WindowEncoder`), then the MLP
    head. Observations are normalised before the encoder, as the MLP's are."""

    is_recurrent = True

    def __init__(
        self,
        obs,
        obs_groups,
        obs_set,
        output_dim,
        hidden_dims=(128,),
        activation: str = "elu",
        obs_normalization: bool = False,
        distribution_cfg: dict | None = None,
        encoder: str = "xl",
        dim: int = 128,
        blocks: int = 4,
        heads: int = 4,
        memory: int = 8,
    ):
        self.latent_dim = dim
        super().__init__(obs, obs_groups, obs_set, output_dim, hidden_dims, activation, obs_normalization,
                         distribution_cfg)  # fmt: skip
        if encoder == "xl":
            self.encoder = TransformerXL(self.obs_dim, dim, blocks, heads, memory)
        elif encoder == "window":
            self.encoder = WindowEncoder(self.obs_dim, dim, blocks, heads, memory)
        else:
            raise ValueError(f"unknown memory encoder {encoder!r}; encoders: xl, window")
        self.state: Memory | None = None
        self._kv: list = []
        """the Transformer-XL's keys and values of the carried memory (a rollout's cache, see forward)"""
        self._kv_params: tuple[int, ...] = ()
        """the encoder parameters' versions when the cache was filled: an optimizer step or a load changes
        them, and the cache is filled again from the carried memory"""

    def _get_latent_dim(self) -> int:
        return self.latent_dim

    def get_latent(self, obs, masks=None, hidden_state=None) -> torch.Tensor:
        x = super().get_latent(obs)
        if masks is None:  # one step of every world: read and advance the carried memory
            if self.state is None or self.state[0].shape[1] != x.shape[0]:
                self.state = self.encoder.blank(x.shape[0])
                self._kv = []
            if not isinstance(self.encoder, TransformerXL):
                z, self.state = self.encoder(x[None], self.state)
                return z[0]
            versions = tuple(p._version for p in self.encoder.parameters())
            if versions != self._kv_params:
                self._kv, self._kv_params = [], versions
            z, self.state = self.encoder(x[None], self.state, cache=self._kv)
            return z[0]
        z, _ = self.encoder(x, hidden_state)
        return unpad_trajectories(z, masks)

    def sequence_latent(self, obs, hidden_state: Memory) -> torch.Tensor:
        """Latents (T, n, dim) over padded trajectories, padding kept (the world model's losses use it)."""
        return self.encoder(super().get_latent(obs), hidden_state)[0]

    def reset(self, dones=None, hidden_state=None) -> None:
        if dones is None:
            self.state, self._kv = hidden_state, []
        elif self.state is not None:
            done = dones.bool()
            for t in self.state:
                t[:, done] = 0.0

    def get_hidden_state(self):
        return self.state

    def detach_hidden_state(self, dones=None) -> None:
        if self.state is not None:
            self.state = tuple(t.detach() for t in self.state)
        self._kv = [(k.detach(), v.detach()) for k, v in self._kv]

    def as_onnx(self, verbose: bool = False) -> nn.Module:
        return _OnnxMemoryModel(self)

    def as_jit(self) -> nn.Module:
        raise NotImplementedError("memory policies export to ONNX (`leglab export`), not TorchScript")


class _OnnxMemoryModel(nn.Module):
    """One deterministic step with the memory as explicit inputs and outputs (memory_in/filled_in ->
    memory_out/filled_out); a controller feeds each step's outputs back and zeros them at a reset."""

    is_recurrent = True

    def __init__(self, model: MemoryModel):
        super().__init__()
        self.obs_normalizer = copy.deepcopy(model.obs_normalizer)
        self.encoder = copy.deepcopy(model.encoder)
        self.mlp = copy.deepcopy(model.mlp)
        self.deterministic_output = model.distribution.as_deterministic_output_module()
        self.input_size = model.obs_dim

    def forward(self, obs: torch.Tensor, memory_in: torch.Tensor, filled_in: torch.Tensor):
        z, (memory, filled) = self.encoder(self.obs_normalizer(obs)[None], (memory_in, filled_in))
        return self.deterministic_output(self.mlp(z[0])), memory, filled

    def get_dummy_inputs(self) -> tuple[torch.Tensor, ...]:
        mem, filled = self.encoder.blank(1)
        return torch.zeros(1, self.input_size), mem, filled

    input_names = ["obs", "memory_in", "filled_in"]
    output_names = ["actions", "memory_out", "filled_out"]
