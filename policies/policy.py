"""A trained actor, rebuilt from a run folder for evaluation, play, render and export."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from rsl_rl.models import MLPModel
from rsl_rl.utils import resolve_class

from ..core.config import EnvCfg
from .checkpoints import latest_checkpoint, load_checkpoint, load_run_config
from .ppo_cfg import PPOCfg


@dataclass
class Policy:
    actor: MLPModel
    env_cfg: EnvCfg
    ppo: PPOCfg
    checkpoint: Path
    iteration: int
    obs_changed: bool = False
    """set when the env state was changed outside a step, so the player re-reads observations"""

    @torch.inference_mode()
    def __call__(self, obs) -> torch.Tensor:
        return self.actor(obs)

    @torch.inference_mode()
    def reset(self, dones: torch.Tensor) -> None:
        """Blank the memory of worlds whose episode ended (call after each env step; MLPs have none)."""
        self.actor.reset(dones)


class LatentTap:
    """The activations of the actor's last hidden layer from its latest forward over all worlds.

    These are the "latent neurons" of the plots, the t-SNE and the recording. `attach` moves the tap to
    another actor (a newly loaded checkpoint).
    """

    def __init__(self, num_envs: int):
        self.num_envs = num_envs
        self.latest: np.ndarray | None = None
        self._handle = None
        self.title = "latent neurons (last hidden layer)"
        """what the latents are, for the plot's title"""

    def attach(self, actor: MLPModel) -> None:
        """Tap a memory policy's memory latent (the LSTM's hidden state, the transformer's z_t), else the MLP's
        last hidden layer."""
        if self._handle is not None:
            self._handle.remove()
        layer, what = latent_layer(actor)
        self.title = f"latent neurons ({what})"
        self._handle = layer.register_forward_hook(self._store)

    def _store(self, module, inputs, output) -> None:
        # PPO mini-batches also pass through here; only a forward over the worlds is a latent sample
        latent = latent_output(output)
        if latent.dim() == 2 and latent.shape[0] == self.num_envs:
            self.latest = latent.detach().numpy()


def latent_layer(model: MLPModel) -> tuple[torch.nn.Module, str]:
    """The module whose output is a model's latent, and what that latent is: a memory policy's memory module
    (rsl_rl's RNN, or our memory encoder), else the MLP's last hidden activation."""
    if model.is_recurrent:
        return (
            (model.rnn, "LSTM hidden state")
            if hasattr(model, "rnn")
            else (model.encoder, "transformer latent z_t")
        )
    if hasattr(model.mlp, "latent"):  # gait experts: the acting expert's
        return model.mlp.latent, "the gait's expert, last hidden layer"
    acts = [m for m in model.mlp if not isinstance(m, torch.nn.Linear)]
    return acts[-1], "last hidden layer"


def latent_output(output) -> torch.Tensor:
    """A latent layer's output as (rows, width): a memory module gives (1, worlds, width) for one step (our
    encoder with its memory beside it), (steps, trajectories, width) over a mini-batch, which stays 3-d."""
    latent = output[0] if isinstance(output, tuple) else output
    return latent[0] if latent.dim() == 3 and latent.shape[0] == 1 else latent


def build_actor(obs, ppo: PPOCfg, num_actions: int) -> MLPModel:
    """The actor of `ppo.policy`, as rsl_rl builds it for training."""
    cfg = ppo.to_rsl_rl()
    actor_class, actor_cfg = resolve_class(cfg["actor"])
    return actor_class(obs, cfg["obs_groups"], "actor", num_actions, **actor_cfg)


def load_policy(run_dir: Path, obs, num_actions: int, checkpoint: Path | None = None) -> Policy:
    """Rebuild the actor of `run_dir` (its latest checkpoint unless one is named) for observations like `obs`."""
    run_dir = Path(run_dir)
    ckpt = Path(checkpoint) if checkpoint else latest_checkpoint(run_dir)
    cfg = load_run_config(ckpt.parent)
    env_cfg, ppo = EnvCfg.from_dict(cfg["env"]), PPOCfg(**cfg["ppo"])
    d = load_checkpoint(ckpt)
    actor = build_actor(obs, ppo, num_actions)
    try:
        # a distilled run's policy is its student
        actor.load_state_dict(d["actor_state_dict"] if "actor_state_dict" in d else d["student_state_dict"])
    except RuntimeError as e:
        from .checkpoints import CheckpointError

        raise CheckpointError(f"checkpoint {ckpt} does not fit this task's actor: {e}") from e
    actor.eval()
    return Policy(actor, env_cfg, ppo, ckpt, int(d.get("iter", 0)))


ROBOT_OVERRIDE: dict[str, str | None] = {}
"""set by eval's, play's and render's --robot: every run then plays on this robot (a moved or edited file of the
run's robot, with the same joints): {"robot": NAME|PATH, "robot_cfg": FILE or None}"""


def run_env_cfg(run_dir: Path) -> EnvCfg:
    cfg = EnvCfg.from_dict(load_run_config(Path(run_dir))["env"])
    if ROBOT_OVERRIDE:
        from ..robots import get_robot

        trained = get_robot(cfg.robot, cfg.robot_cfg) if _robot_exists(cfg) else None
        cfg.robot, cfg.robot_cfg = ROBOT_OVERRIDE["robot"], ROBOT_OVERRIDE.get("robot_cfg")
        now = get_robot(cfg.robot, cfg.robot_cfg)
        if trained is not None and (now.num_joints, now.num_feet) != (trained.num_joints, trained.num_feet):
            raise ValueError(
                f"{run_dir} trained {trained.name} ({trained.num_joints} joints, {trained.num_feet} legs); "
                f"--robot {cfg.robot} has {now.num_joints} joints and {now.num_feet} legs"
            )
    return cfg


def _robot_exists(cfg: EnvCfg) -> bool:
    from ..robots import ROBOTS, is_robot_path

    return cfg.robot in ROBOTS if not is_robot_path(cfg.robot) else Path(cfg.robot).is_file()


def export_run(run_dir: Path, out: Path | None = None, checkpoint: Path | None = None) -> Path:
    """Re-export a run's latest checkpoint (or `checkpoint`) with its deploy contract (default RUN/policy.onnx)."""
    from ..core.env import VelocityEnv
    from ..deploy.export import export_onnx

    run_dir = Path(run_dir)
    ckpt = Path(checkpoint) if checkpoint else latest_checkpoint(run_dir)
    cfg = run_env_cfg(run_dir)
    cfg.num_envs = 1
    env = VelocityEnv(cfg)
    policy = load_policy(run_dir, env.get_observations(), env.num_actions, ckpt)
    method = load_run_config(run_dir).get("method", "inl")
    path = out or run_dir / "policy.onnx"
    return export_onnx(policy.actor, env, path, method, ckpt.name, policy.iteration, policy.ppo.policy)
