"""rsl_rl PPO configuration (the OnPolicyRunner's train_cfg), as a typed dataclass."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field


@dataclass
class PPOCfg:
    num_steps_per_env: int = 24
    """rollout length per env per iteration [env steps]"""
    save_interval: int = 25
    """iterations between checkpoints; a SIGKILL loses at most this many"""
    hidden_dims: list[int] = field(default_factory=lambda: [128, 128, 128])
    """actor and critic MLP widths"""
    activation: str = "elu"
    init_std: float = 0.5
    """initial action noise std (in policy output units)"""
    learning_rate: float = 1e-3
    num_learning_epochs: int = 4
    num_mini_batches: int = 4
    entropy_coef: float = 0.005
    gamma: float = 0.99
    lam: float = 0.95
    desired_kl: float = 0.01
    clip_param: float = 0.2
    max_grad_norm: float = 1.0
    anneal_from: float = 0.5
    """fraction of the budget after which the action noise is annealed (1.0 turns it off)"""
    final_std: float = 0.1
    """action noise std at the end of the budget; a policy trained under less noise acts as it was trained
    when evaluated deterministically (measured: with the noise left at 0.45, the mean action ran 0.3 m/s fast)"""

    def max_std(self, fraction: float) -> float:
        """Upper bound on the action std at this fraction of the training budget."""
        if fraction <= self.anneal_from:
            return 1e6
        a = min((fraction - self.anneal_from) / max(1.0 - self.anneal_from, 1e-9), 1.0)
        return self.init_std + a * (self.final_std - self.init_std)

    def to_rsl_rl(self) -> dict:
        model = {
            "hidden_dims": list(self.hidden_dims),
            "activation": self.activation,
            "obs_normalization": True,
        }
        return {
            "num_steps_per_env": self.num_steps_per_env,
            "save_interval": self.save_interval,
            "obs_groups": {"actor": ["actor"], "critic": ["critic"]},
            "actor": {
                "class_name": "MLPModel",
                **model,
                "distribution_cfg": {"class_name": "GaussianDistribution", "init_std": self.init_std},
            },
            "critic": {"class_name": "MLPModel", **model},
            "algorithm": {
                "class_name": "PPO",
                "learning_rate": self.learning_rate,
                "num_learning_epochs": self.num_learning_epochs,
                "num_mini_batches": self.num_mini_batches,
                "entropy_coef": self.entropy_coef,
                "gamma": self.gamma,
                "lam": self.lam,
                "desired_kl": self.desired_kl,
                "clip_param": self.clip_param,
                "max_grad_norm": self.max_grad_norm,
                "schedule": "adaptive",
                "value_loss_coef": 1.0,
                "use_clipped_value_loss": True,
            },
            "logger": "tensorboard",
            "check_for_nan": True,
        }

    def to_dict(self) -> dict:
        return asdict(self)
