"""rsl_rl PPO configuration (the OnPolicyRunner's train_cfg), as a typed dataclass."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace

from ..core.config import EnvCfg
from ..core.terrain import is_preset

POLICIES = {
    "mlp": "an MLP on the proprioceptive observation",
    "lstm": "rsl_rl's LSTM, then an MLP",
    "window": "a BERT-like transformer over the last `memory` observations, no memory beyond them",
    "huwo": "seed 002's Transformer-XL actor and critic with a world model (dynamics head, latent regression)",
    "oracle": "an MLP that also sees the privileged observation (ground heights, friction, pushes)",
}
"""the policy families of `leglab train --policy`"""

SMALL_UPDATE = {"hidden_dims": [64, 64, 64], "num_learning_epochs": 2, "num_mini_batches": 8}
"""PPO for an MLP on the plain task (`is_plain`: the default trot): 64-wide layers and two passes over each
rollout in 8 minibatches, instead of 128 wide and 4 × 4. Measured on the trot (reports/inl_vs_iml/NOTES.md, "The
PPO loop"): the update takes 0.16-0.19 s of an iteration instead of 0.40-0.43 s, and the trot met its gait
target at 0.63, 0.63 and 0.75 M env steps (seeds 0-2)"""


RUN_SHAPE = (
    "policy",
    "hidden_dims",
    "memory_dim",
    "memory",
    "blocks",
    "heads",
    "num_learning_epochs",
    "num_mini_batches",
    "gait_experts",
    "gait_slice",
)
"""the fields a resumed run keeps from its own config: its checkpoint's shapes and its update"""


def is_plain(env: EnvCfg) -> bool:
    """The task `SMALL_UPDATE` was measured on: the built-in quadruped, one gait, a preset ground, no DR (the
    default trot and its single-gait siblings). Other robots keep the general update until measured."""
    one_gait = len(env.commands.gaits) <= 1
    return (
        env.robot == "quadruped"
        and one_gait
        and not env.dr.enabled
        and is_preset(env.terrain, env.terrain_level)
    )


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
    """fraction of the budget after which the action noise is annealed (1.0 turns it off); an --env-steps
    budget is the run's whole (a resumed run anneals on from its steps), --minutes and --iterations this call's"""
    final_std: float = 0.1
    """action noise std at the end of the budget; a policy trained under less noise acts as it was trained
    when evaluated deterministically (measured: with the noise left at 0.45, the mean action ran 0.3 m/s fast)"""

    policy: str = "mlp"
    """the policy family: mlp, lstm, window, huwo or oracle (see POLICIES)"""
    memory_dim: int = 128
    """width of a memory policy's latent: the LSTM's hidden state, the transformers' embedding"""
    memory: int = 8
    """steps a transformer reads back: Transformer-XL's memory, the window's length (Table 1: 8 and 8)"""
    blocks: int = 4
    """transformer blocks (Table 1: 4)"""
    heads: int = 4
    """attention heads (Table 1: 4)"""
    estimator: bool = True
    """huwo: the dynamics model predicting s_{t+1} from the critic's latent (off: "w/o estimator")"""
    regression: bool = True
    """huwo: the actor's latent regressed onto the critic's, eq. 4 (off: "w/o regression")"""
    estimator_lr: float = 1e-6
    """huwo: the dynamics model's learning rate (Table 1)"""
    regression_lr: float = 1e-6
    """huwo: the latent regression's learning rate (Table 1)"""
    alpha1: float = 5.0
    """huwo: weight of eq. 3's latent-entropy term"""
    alpha2: float = 0.01
    """huwo: weight of eq. 3's cross-entropy term"""

    gait_experts: bool = False
    """mlp and oracle with several gaits: one MLP per gait in the actor and in the critic, the gait one-hot
    picking which acts (policies.gait_experts); off, every gait shares all weights"""
    gait_slice: list[int] = field(default_factory=list)
    """the gait one-hot's columns [start, stop) in the observation; the Trainer sets it from the env"""

    @staticmethod
    def for_policy(policy: str, **overrides) -> PPOCfg:
        """The defaults of a policy family: huwo takes Table 1's PPO rate and entropy coefficient."""
        if policy not in POLICIES:
            raise ValueError(f"unknown policy {policy!r}; policies: {', '.join(POLICIES)}")
        base = {"huwo": {"learning_rate": 1e-4, "entropy_coef": 1e-5}}.get(policy, {})
        return PPOCfg(policy=policy, **(base | overrides))

    @staticmethod
    def for_task(env: EnvCfg, policy: str = "mlp", **overrides) -> PPOCfg:
        """The defaults for training `policy` on `env`: the plain task takes `SMALL_UPDATE`; terrain types and
        the grid, several gaits, DR, other robots and the other families keep `for_policy`'s. `overrides` win
        over both."""
        small = SMALL_UPDATE if policy == "mlp" and is_plain(env) else {}
        return PPOCfg.for_policy(policy, **(small | overrides))

    def resumed_as(self, saved: dict) -> PPOCfg:
        """This config with the networks and the update a run was trained with (`saved`, its config.json's
        "ppo"), so a resumed run goes on as it began, also after the defaults changed."""
        return replace(self, **{k: saved[k] for k in RUN_SHAPE if k in saved})

    @property
    def height_scan(self) -> bool:
        """Whether this family's training turns the height scan on by default (the oracle's actor reads it,
        huwo's critic predicts it)."""
        return self.policy in ("oracle", "huwo")

    @property
    def actor_reads_privileged(self) -> bool:
        """Whether the actor's observation holds the privileged group (the oracle's: ground heights, friction and,
        with DR on, its drawn values), so the actor can only act on a task that provides them."""
        return self.policy == "oracle"

    @property
    def recurrent(self) -> bool:
        """Whether the actor carries memory between steps (and a deployed controller must feed it back)."""
        return self.policy in ("lstm", "window", "huwo")

    def max_std(self, fraction: float) -> float:
        """Upper bound on the action std at this fraction of the training budget."""
        if fraction <= self.anneal_from:
            return 1e6
        a = min((fraction - self.anneal_from) / max(1.0 - self.anneal_from, 1e-9), 1.0)
        return self.init_std + a * (self.final_std - self.init_std)

    def models(self) -> tuple[dict, dict]:
        """rsl_rl's actor and critic configs for this policy family (class_name and arguments)."""
        if self.policy not in POLICIES:
            raise ValueError(f"unknown policy {self.policy!r}; policies: {', '.join(POLICIES)}")
        mlp = {"class_name": "MLPModel", "hidden_dims": list(self.hidden_dims)}
        if self.policy == "lstm":
            mlp |= {"class_name": "RNNModel", "rnn_type": "lstm", "rnn_hidden_dim": self.memory_dim}
        transformer = {
            "hidden_dims": [self.memory_dim],
            "dim": self.memory_dim,
            "blocks": self.blocks,
            "heads": self.heads,
            "memory": self.memory,
        }
        if self.policy == "window":
            mlp = {"class_name": "leglab.policies.memory:MemoryModel", "encoder": "window", **transformer}
        if self.gait_experts:
            if self.policy not in ("mlp", "oracle"):
                raise ValueError(
                    f"gait experts are MLPs: --gait-experts takes mlp or oracle, not {self.policy}"
                )
            mlp = {
                "class_name": "leglab.policies.gait_experts:GaitExpertModel",
                "hidden_dims": list(self.hidden_dims),
                "gait_slice": list(self.gait_slice),
            }
        actor, critic = dict(mlp), dict(mlp)
        if self.policy == "huwo":
            actor = {"class_name": "leglab.policies.memory:MemoryModel", **transformer}
            critic = {"class_name": "leglab.policies.huwo:HuwoCritic", **transformer}
        common = {"activation": self.activation, "obs_normalization": True}
        dist = {"distribution_cfg": {"class_name": "GaussianDistribution", "init_std": self.init_std}}
        return actor | common | dist, critic | common

    def to_rsl_rl(self) -> dict:
        actor, critic = self.models()
        algorithm = {"class_name": "PPO"}
        if self.policy == "huwo":
            algorithm = {
                "class_name": "leglab.policies.huwo:HuwoPPO",
                "estimator": self.estimator,
                "regression": self.regression,
                "estimator_lr": self.estimator_lr,
                "regression_lr": self.regression_lr,
                "alpha1": self.alpha1,
                "alpha2": self.alpha2,
            }
        return {
            "num_steps_per_env": self.num_steps_per_env,
            "save_interval": self.save_interval,
            "obs_groups": {
                "actor": ["actor", "privileged"] if self.actor_reads_privileged else ["actor"],
                "critic": ["critic"],
            },  # fmt: skip
            "actor": actor,
            "critic": critic,
            "algorithm": {
                **algorithm,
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
            "check_for_nan": False,  # VelocityEnv checks its outputs in numpy, naming the term
        }

    def to_dict(self) -> dict:
        return asdict(self)
