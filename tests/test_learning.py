"""Real rsl_rl PPO on the real task, bounded in iterations: the quadruped learns to walk forward."""

import numpy as np
import pytest

from leglab.core.config import EnvCfg
from leglab.policies.evaluate import EvalCommand, evaluate
from leglab.policies.ppo_cfg import PPOCfg
from leglab.policies.train import Trainer

pytestmark = pytest.mark.slow
ITERATIONS = 200  # the command response emerges after ~125 iterations (seed 0); 150 gave 0.17 m/s


def test_instructed_trot_learns_to_follow_a_forward_command(tmp_path):
    run = tmp_path / "learn"
    trainer = Trainer(EnvCfg(num_envs=512, seed=0), PPOCfg(), run, quiet=True)
    trainer.run(iterations=ITERATIONS)
    res = evaluate(run, EvalCommand(vx=0.5), seconds=6.0, num_envs=16)
    assert res["vx_mean"] > 0.2, res
    assert res["survival"] >= 0.9, res
    still = evaluate(run, EvalCommand(vx=0.0), seconds=6.0, num_envs=16)
    assert still["vx_mean"] < res["vx_mean"] - 0.1, "the command, not a fixed gait, sets the speed"
    assert np.isfinite(res["vx_error"])
