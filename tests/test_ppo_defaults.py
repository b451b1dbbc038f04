"""Which PPO settings a task trains with (issue 19: the plain trot's smaller update), and a resumed run keeping
its own."""

import json

from leglab.app.train_cmd import Train
from leglab.core.config import EnvCfg
from leglab.policies.ppo_cfg import SMALL_UPDATE, PPOCfg
from leglab.policies.train import Trainer


def shape(ppo: PPOCfg) -> tuple:
    return list(ppo.hidden_dims), ppo.num_learning_epochs, ppo.num_mini_batches


GENERAL = shape(PPOCfg())
SMALL = (SMALL_UPDATE["hidden_dims"], SMALL_UPDATE["num_learning_epochs"], SMALL_UPDATE["num_mini_batches"])


def test_the_plain_trot_takes_the_small_update_and_every_harder_task_keeps_the_general_one():
    assert SMALL != GENERAL
    assert shape(PPOCfg.for_task(EnvCfg())) == SMALL
    assert shape(PPOCfg.for_task(EnvCfg(terrain="rock"))) == SMALL  # a preset ground is still the plain task
    several = EnvCfg()
    several.commands.gaits = ("trot", "pace")
    randomized = EnvCfg()
    randomized.dr.enabled = True
    harder = {
        "the grid": EnvCfg(terrain="grid"),
        "a terrain type": EnvCfg(terrain="stairs_up", terrain_level=3),
        "rough at a level (the type, not the preset)": EnvCfg(terrain="rough", terrain_level=0),
        "several gaits": several,
        "domain randomization": randomized,
        "another robot (not measured)": EnvCfg(robot="biped", gait="walk"),
    }
    for why, env in harder.items():
        assert shape(PPOCfg.for_task(env)) == GENERAL, why
    for policy in ("lstm", "oracle", "huwo"):
        ppo = PPOCfg.for_task(EnvCfg(), policy)
        assert (ppo.policy, ppo.num_learning_epochs, ppo.num_mini_batches) == (policy, *GENERAL[1:]), policy
    assert PPOCfg.for_task(EnvCfg(), "huwo").learning_rate == 1e-4  # the family's own defaults stay
    assert PPOCfg.for_task(EnvCfg(), hidden_dims=[32]).hidden_dims == [32]  # an explicit setting wins


def test_leglab_train_trains_what_for_task_gives():
    assert shape(Train().ppo_cfg()) == SMALL
    assert shape(Train(terrain="grid").ppo_cfg()) == GENERAL
    assert shape(Train(gaits=("step", "trot")).ppo_cfg()) == GENERAL
    assert Train(hidden_dims=(48, 24)).ppo_cfg().hidden_dims == [48, 24]


def test_a_run_resumed_after_the_defaults_changed_goes_on_with_its_own_networks_and_update(tmp_path):
    run = tmp_path / "old"
    cfg = EnvCfg(num_envs=8)
    Trainer(cfg, PPOCfg(num_steps_per_env=4), run, quiet=True).run(iterations=1)  # as runs trained before
    again = Trainer(
        EnvCfg(num_envs=8), PPOCfg.for_task(cfg, num_steps_per_env=4), run, resume=True, quiet=True
    )
    assert shape(again.ppo) == GENERAL
    again.run(iterations=1)
    assert json.loads((run / "config.json").read_text())["ppo"]["hidden_dims"] == GENERAL[0]
    fresh = Trainer(
        EnvCfg(num_envs=8), PPOCfg.for_task(cfg, num_steps_per_env=4), tmp_path / "new", quiet=True
    )
    assert shape(fresh.ppo) == SMALL
