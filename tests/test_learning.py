"""Real rsl_rl PPO on the real task, bounded in iterations: the quadruped learns to walk forward."""

import numpy as np
import pytest

from leglab.core.config import EnvCfg
from leglab.policies.evaluate import EvalCommand, evaluate
from leglab.policies.ppo_cfg import PPOCfg
from leglab.policies.train import Trainer

pytestmark = pytest.mark.slow
ITERATIONS = 60
"""0.74 M env steps, with the defaults `leglab train` gives the plain trot (3 × 64, 2 epochs × 8 minibatches).
Seed 0's curve (evaluated as below, 2026-12-22): vx error 0.32 / 0.17 / 0.076 / 0.038 / 0.044, yaw error 0.61 /
0.32 / 0.17 / 0.15 / 0.14 and contact match 0.76 / 0.77 / 0.83 / 0.85 / 0.86 at 30 / 40 / 50 / 60 / 70 iterations
(with 3 × 128 and 4 × 4 it was 0.089, 0.18 and 0.80 at 60); untrained, the feedforward alone gives vx error 0.39,
yaw error 1.03, contact match 0.66. At 60 the bounds below keep a margin of 2.7× on both errors, and the bounds
already hold at 50"""


@pytest.mark.long
def test_instructed_trot_learns_to_follow_a_forward_command(tmp_path):
    run = tmp_path / "learn"
    cfg = EnvCfg(num_envs=512, seed=0)
    trainer = Trainer(cfg, PPOCfg.for_task(cfg), run, quiet=True)  # the defaults `leglab train` trains with
    trainer.run(iterations=ITERATIONS)
    res = evaluate(run, EvalCommand(vx=0.5), seconds=6.0, num_envs=16)
    assert res["vx_error"] < 0.2 and res["yaw_error"] < 0.4, res
    assert res["contact_match"] > 0.74, res  # the instructed trot, not just the speed
    assert res["survival"] >= 0.9, res
    still = evaluate(run, EvalCommand(vx=0.0), seconds=6.0, num_envs=16)
    assert still["vx_mean"] < res["vx_mean"] - 0.1, "the command, not a fixed gait, sets the speed"
    assert np.isfinite(res["vx_error"])
