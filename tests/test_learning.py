"""Real rsl_rl PPO on the real task, bounded in iterations: the quadruped learns to walk forward."""

import numpy as np
import pytest

from leglab.core.config import EnvCfg
from leglab.policies.evaluate import EvalCommand, evaluate
from leglab.policies.ppo_cfg import PPOCfg
from leglab.policies.train import Trainer

pytestmark = pytest.mark.slow
ITERATIONS = 80
"""0.98 M env steps. Seed 0 meets every trot target from 61 iterations on (0.75 M: vx error 0.05, yaw error
0.16, contact match 0.80); untrained, the feedforward alone gives vx error 0.39, yaw error 1.03, contact
match 0.66"""


@pytest.mark.long
def test_instructed_trot_learns_to_follow_a_forward_command(tmp_path):
    run = tmp_path / "learn"
    trainer = Trainer(EnvCfg(num_envs=512, seed=0), PPOCfg(), run, quiet=True)
    trainer.run(iterations=ITERATIONS)
    res = evaluate(run, EvalCommand(vx=0.5), seconds=6.0, num_envs=16)
    assert res["vx_error"] < 0.2 and res["yaw_error"] < 0.4, res
    assert res["contact_match"] > 0.74, res  # the instructed trot, not just the speed
    assert res["survival"] >= 0.9, res
    still = evaluate(run, EvalCommand(vx=0.0), seconds=6.0, num_envs=16)
    assert still["vx_mean"] < res["vx_mean"] - 0.1, "the command, not a fixed gait, sets the speed"
    assert np.isfinite(res["vx_error"])
