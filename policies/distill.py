"""Teacher-student (`leglab train --teacher RUN`): a privileged teacher distilled into a proprioceptive
student with memory, RMA-style.

rsl_rl's Distillation does the DAgger-style part: the student acts, the teacher labels every step, and the
student clones the teacher's actions (truncated backpropagation through its memory). RMA's part is added
here: the student's memory latent (the LSTM's hidden state, the transformer's z_t) is regressed onto the
teacher's latent (its last hidden layer), so the history encoder learns what the privileged state told the
teacher.
"""

from __future__ import annotations

from pathlib import Path

import torch
import torch.nn as nn
import torch.nn.functional as F
from rsl_rl.algorithms import Distillation

from .checkpoints import load_checkpoint, load_run_config
from .policy import latent_layer, latent_output
from .ppo_cfg import PPOCfg


class StudentTeacher(Distillation):
    def __init__(self, student, teacher, storage, latent_coef: float = 1.0, **kwargs):
        super().__init__(student, teacher, storage, **kwargs)
        self.latent_coef = latent_coef
        if not student.is_recurrent:
            raise ValueError(
                "a student reads its history: give it a memory policy (--policy lstm, window or huwo)"
            )
        width = teacher.mlp[-1].in_features if isinstance(teacher.mlp[-1], nn.Linear) else None
        if width != student.latent_dim:
            raise ValueError(
                f"the student's latent ({student.latent_dim} wide) must match the teacher's last hidden layer "
                f"({width}): set --memory-dim {width}"
            )
        # rsl_rl's update calls loss_fn(student actions, teacher actions) right after the student's forward
        # over the batch; the hooks keep that forward's input and latent for the latent term
        self._obs = self._z = self._zt = None
        student.register_forward_pre_hook(lambda m, args: setattr(self, "_obs", args[0]))
        latent_layer(student)[0].register_forward_hook(lambda m, i, o: setattr(self, "_z", latent_output(o)))
        latent_layer(teacher)[0].register_forward_hook(lambda m, i, o: setattr(self, "_zt", o))
        behaviour = self.loss_fn
        self.latent_losses: list[float] = []

        def loss(actions: torch.Tensor, teacher_actions: torch.Tensor) -> torch.Tensor:
            with torch.no_grad():
                self.teacher(self._obs)
            latent = F.mse_loss(self._z, self._zt.detach())
            self.latent_losses.append(latent.item())
            return behaviour(actions, teacher_actions) + self.latent_coef * latent

        self.loss_fn = loss

    @property
    def actor(self):
        """The policy being trained (what the trainer taps, anneals and exports), as PPO's actor is."""
        return self.student

    @property
    def critic(self):
        return self.teacher

    def update(self) -> dict[str, float]:
        self.latent_losses.clear()
        losses = super().update()
        losses["latent"] = sum(self.latent_losses) / max(len(self.latent_losses), 1)
        return losses


def teacher_run(path: Path) -> tuple[dict, PPOCfg, dict]:
    """A teacher run's config, its policy family and its latest checkpoint (an actor trained with PPO)."""
    from .checkpoints import CheckpointError, latest_checkpoint

    path = Path(path)
    cfg = load_run_config(path)
    ppo = PPOCfg(**cfg["ppo"])
    d = load_checkpoint(latest_checkpoint(path))
    if "actor_state_dict" not in d:
        raise CheckpointError(f"{path} is not a PPO run (its checkpoint holds no actor to teach with)")
    return cfg, ppo, d


def distillation_cfg(student: PPOCfg, teacher: PPOCfg) -> dict:
    """rsl_rl's runner config for distilling `teacher`'s actor into `student`'s."""
    s, t = student.to_rsl_rl(), teacher.to_rsl_rl()
    return {
        "num_steps_per_env": s["num_steps_per_env"],
        "save_interval": s["save_interval"],
        "obs_groups": {"student": s["obs_groups"]["actor"], "teacher": t["obs_groups"]["actor"]},
        "student": s["actor"],
        "teacher": t["actor"],
        "algorithm": {
            "class_name": "leglab.policies.distill:StudentTeacher",
            "num_learning_epochs": 1,
            "gradient_length": 15,
            "learning_rate": 1e-3,
            "max_grad_norm": 1.0,
            "loss_type": "mse",
            "latent_coef": 1.0,
        },
        "logger": "tensorboard",
        "check_for_nan": False,  # VelocityEnv checks its outputs in numpy, naming the term
    }
