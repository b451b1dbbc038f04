import json
import subprocess
import sys
from pathlib import Path

import pytest

from leglab.app.cli import main
from leglab.policies.checkpoints import list_checkpoints

LEGLAB = [sys.executable, "-m", "leglab"]
EVAL_KEYS = {"vx_error", "vy_error", "yaw_error", "vx_mean", "survival", "contact_match"}


def run(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([*LEGLAB, *args], capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("run") / "tiny"
    assert main(["train", "--num-envs", "16", "--iterations", "2", "--run-dir", str(d)]) == 0
    return d


def test_train_writes_checkpoint_config_tensorboard_and_onnx(tiny_run):
    names = {p.name for p in tiny_run.iterdir()}
    assert {"config.json", "policy.onnx"} <= names
    assert any(n.startswith("model_") for n in names)
    assert any(n.startswith("events.out.tfevents") for n in names)
    cfg = json.loads((tiny_run / "config.json").read_text())
    assert cfg["env"]["gait"] == "trot" and cfg["env"]["action"]["kind"] == "instruction"


def test_eval_json_last_line_has_the_documented_keys(tiny_run):
    r = run("eval", "--run-dir", str(tiny_run), "--seconds", "2", "--num-envs", "4", "--json")
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout.strip().splitlines()[-1])
    assert EVAL_KEYS <= set(res)
    assert 0.0 <= res["survival"] <= 1.0 and 0.0 <= res["contact_match"] <= 1.0
    assert res["vx_error"] >= 0.0


def test_eval_runs_the_checkpoint_it_is_given_and_names_the_ones_there_for_a_missing_one(tiny_run):
    first, last = list_checkpoints(tiny_run)[0], list_checkpoints(tiny_run)[-1]
    assert first != last
    args = ("eval", "--run-dir", str(tiny_run), "--seconds", "1", "--num-envs", "2", "--json")
    r = run(*args, "--checkpoint", str(first))
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout.strip().splitlines()[-1])
    assert Path(res["checkpoint"]) == first and res["iteration"] == 0
    r = run(*args, "--checkpoint", str(tiny_run / "model_99.pt"))
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "no checkpoint" in r.stderr and last.name in r.stderr


def test_eval_without_checkpoint_is_a_clear_error(tmp_path):
    r = run("eval", "--run-dir", str(tmp_path))
    assert r.returncode == 2 and "no checkpoint" in r.stderr and "Traceback" not in r.stderr


def test_eval_on_another_robot_needs_the_same_joints(tiny_run):
    r = run("eval", "--run-dir", str(tiny_run), "--robot", "biped")
    assert r.returncode == 2 and "12 joints and 2 legs" in r.stderr and "Traceback" not in r.stderr


def test_eval_with_corrupt_checkpoint_is_a_clear_error(tiny_run, tmp_path):
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "config.json").write_text((tiny_run / "config.json").read_text())
    (bad / "model_7.pt").write_bytes(b"not a checkpoint at all")
    r = run("eval", "--run-dir", str(bad))
    assert r.returncode == 2 and "corrupt" in r.stderr and "Traceback" not in r.stderr


@pytest.mark.parametrize(
    "args, message",
    [
        (["train", "--robot", "go3"], "valid robots: bennett, biped, quadruped"),
        (["train", "--robot", "nowhere/robot.xml"], "no robot file nowhere/robot.xml"),
        (
            ["train", "--robot", "biped", "--gait", "trot"],
            "valid gaits: stand, step, walk, level_walk, march",
        ),
        (["train", "--robot", "biped", "--robot-cfg", "x.json"], "applies to a robot file"),
        (["robots", "inspect"], "give the robot file to inspect"),
        (["train", "--gait", "gallop"], "valid gaits: stand, step, trot, pace, bound, pronk"),
        (["train", "--action", "torque"], "valid actions: instruction, joint"),
        (["train", "--num-envs", "0"], "--num-envs must be positive"),
        (["train", "--minutes", "-1"], "--minutes must be positive"),
        (["train", "--method", "dagger"], "valid methods: inl, mimic, bc_curriculum"),
        (["train", "--terrain", "lava"], "valid terrains: flat, rock, moss, snow, sand"),
        (["train", "--gaits", "trot", "gallop"], "valid gaits: stand, step, trot"),
        (["eval", "--run-dir", "runs/none", "--terrain", "lava"], "valid terrains"),
        (["report", "gaits", "--gaits", "gallop"], "valid gaits: stand, step, trot"),
        (["report", "gaits", "--methods", "dagger"], "valid methods: inl, mimic, bc_curriculum"),
        (["report", "gaits", "--gait-factor", "0"], "--gait-factor must be at least 1"),
        (["report", "gaits", "--gaits", "pace"], "must include trot"),
        (["bench", "--browser", "--changes", "0"], "--changes must be at least 1"),
        (["train", "--env-steps", "0"], "--env-steps must be positive"),
        (["train", "--terrain", "moss", "--level", "3"], "--level applies to a terrain type"),
        (["train", "--terrain", "stairs_up", "--level", "10"], "terrain_level must be in 0..9"),
        (["eval", "--run-dir", "runs/none", "--terrain", "lava", "--level", "2"], "valid terrains"),
        (["report", "terrain", "--env-steps", "0"], "--env-steps must be positive"),
        (["serve", "--stream-cpu", "0"], "--stream-cpu is a share of the machine's CPU, in (0, 1]"),
        (["train", "--set", "env.commands.gait_shar=0.5"], "has no field 'gait_shar'; valid: vx, vy"),
        (["train", "--set", "env.action.stride=fast"], "'fast' does not fit the field (float, now 1.0)"),
        (["train", "--set", "world.seed=1"], "KEY starts with one of env, ppo"),
        (["train", "--set", "env.seed"], "--set takes KEY=VALUE"),
        (["train", "--set", "env.commands=1"], "name one of its fields (vx, vy"),
        (["train", "--set", "env.commands.gait_change_share=1.5"], "gait_change_share must be in [0, 1]"),
        (["serve", "--set", "ppo.num_mini_batchs=8"], "has no field 'num_mini_batchs'"),
        (["serve", "--stream-cpu", "1.5"], "--stream-cpu is a share of the machine's CPU, in (0, 1]"),
        (
            ["train", "--env-steps", "100", "--iterations", "2"],
            "give one of --minutes, --iterations or --env-steps",
        ),
    ],
)
def test_bad_train_arguments_name_the_valid_values(args, message, capsys):
    assert main(args) == 2
    assert message in capsys.readouterr().err


def test_sigkill_loses_at_most_one_interval_and_resume_continues(tmp_path, sigkill_training):
    d = sigkill_training(tmp_path / "killed", iterations=200)
    assert not list(d.glob("*.tmp")) or all(not t.name.startswith("model_25") for t in d.glob("*.tmp"))
    r = run("train", "--num-envs", "16", "--iterations", "2", "--run-dir", str(d), "--resume")
    assert r.returncode == 0, r.stderr
    assert "resuming from" in r.stdout and "model_25.pt" in r.stdout
    iters = sorted(int(p.stem.split("_")[1]) for p in d.glob("model_*.pt"))
    assert iters[-1] == 27


def test_env_steps_stop_at_the_first_iteration_boundary_past_them_and_resume_counts_what_was_done(tmp_path):
    d = tmp_path / "budget"
    per_it = 24 * 16  # steps per env per iteration × worlds
    assert main(["train", "--num-envs", "16", "--env-steps", "1000", "--run-dir", str(d), "--no-record"]) == 0
    steps = [int(line.split(",")[1]) for line in (d / "progress.csv").read_text().splitlines()[1:]]
    assert steps[-1] >= 1000 > steps[-1] - per_it  # 3 iterations: 1152 steps
    args = [
        "train",
        "--num-envs",
        "16",
        "--env-steps",
        "2000",
        "--run-dir",
        str(d),
        "--no-record",
        "--resume",
    ]
    assert main(args) == 0
    steps = [int(line.split(",")[1]) for line in (d / "progress.csv").read_text().splitlines()[1:]]
    assert steps[-1] >= 2000 > steps[-1] - per_it and len(steps) == 6, steps  # 3 more, not 6 more
    ckpts = sorted(p.name for p in d.glob("model_*.pt"))
    assert main(args) == 0  # the run already holds them: nothing more is trained, and no checkpoint is added
    assert len((d / "progress.csv").read_text().splitlines()[1:]) == 6
    assert sorted(p.name for p in d.glob("model_*.pt")) == ckpts


def test_a_run_resumed_to_its_env_step_budget_anneals_the_action_noise_on_from_where_it_stopped(tmp_path):
    from leglab.core.config import EnvCfg
    from leglab.policies.ppo_cfg import PPOCfg
    from leglab.policies.train import Trainer

    run, per_it = tmp_path / "r", 24 * 16
    Trainer(EnvCfg(num_envs=16), PPOCfg(), run, quiet=True).run(iterations=4)  # stopped at half its budget
    again = Trainer(EnvCfg(num_envs=16), PPOCfg(), run, resume=True, quiet=True)
    caps = []
    again.listeners.append(
        lambda s: caps.append((s.fraction_done, again.runner.alg.actor.distribution.std_range[1]))
    )
    again.run(env_steps=8 * per_it)
    # the budget is the run's: 5/8 .. 8/8 of it, not 1/4 .. 4/4 of this call (the cap lifted to 1e6 again)
    assert [f for f, _ in caps] == [5 / 8, 6 / 8, 7 / 8, 1.0]
    assert [c for _, c in caps] == pytest.approx([PPOCfg().max_std(f) for f, _ in caps])
    assert caps[0][1] < PPOCfg().init_std


def test_eval_with_gait_switches_reports_switch_survival_through_every_gait(tiny_run):
    r = run(
        "eval",
        "--run-dir",
        str(tiny_run),
        "--seconds",
        "1",
        "--num-envs",
        "4",
        "--gait-switch-every",
        "0.5",
        "--json",
    )
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout.strip().splitlines()[-1])
    assert EVAL_KEYS | {"switch_survival", "switch_vx_error", "switch_contact_match"} <= set(res)
    # a one-gait run goes through every gait with a swing, starting at its own
    assert res["switch_gaits"] == ["trot", "pace", "bound", "pronk", "step"] and res["switch_every_s"] == 0.5
    assert 0.0 <= res["switch_survival"] <= 1.0
    # each fallen world counted once, under the change it fell in
    assert sum(res["switch_falls"].values()) == round((1 - res["switch_survival"]) * 4)
    cycle = res["switch_gaits"]
    changes = {"trot"} | {f"{a} → {b}" for a, b in zip(cycle, cycle[1:] + cycle[:1], strict=True)}
    assert set(res["switch_falls"]) <= changes
    bad = run("eval", "--run-dir", str(tiny_run), "--gait-switch-every", "0")
    assert bad.returncode == 2 and "--gait-switch-every must be positive" in bad.stderr
    assert res["gait_change_phase"] is None  # as the run trained
    bad = run("eval", "--run-dir", str(tiny_run), "--gait-change-phase", "1.5")
    assert bad.returncode == 2 and "--gait-change-phase must be in [0, 1)" in bad.stderr


def test_eval_can_start_a_run_s_gait_changes_at_a_phase_it_did_not_train_with(tiny_run):
    from leglab.policies.evaluate import EvalCommand, fixed_command_env

    env, _, _ = fixed_command_env(tiny_run, EvalCommand(), 2, 1.0)
    assert env.blend.start_phase is None
    env, _, _ = fixed_command_env(tiny_run, EvalCommand(), 2, 1.0, gait_change_phase=0.5)
    assert env.blend.start_phase == 0.5 and env.cfg.action.gait_change_phase == 0.5


def test_bench_splits_an_iteration_into_rollout_and_update(capsys):
    """The figures the PPO-loop ratio is read from: a rollout that holds at least the physics, an update,
    and the ceiling that update leaves, which no measured ratio can pass. The limit is timed in turns with the
    iterations, one turn each, so the ratio is that of two figures taken in the same seconds."""
    assert main(["bench", "--num-envs", "32", "--seconds", "0.3", "--iterations", "2", "--json"]) == 0
    res = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert res["train_ratio"] == pytest.approx(res["train_sps"] / res["limit_sps"])
    assert len(res["train_ratio_turns"]) == 2 and all(0 < r < 1.5 for r in res["train_ratio_turns"])
    assert res["collect_s_per_it"] > 0 and res["update_s_per_it"] > 0
    assert 0 < res["update_share"] < 1
    assert res["train_ratio"] <= res["ratio_ceiling_with_this_update"] * 1.1


def test_bench_policy_counts_each_familys_work_and_the_ceiling_it_leaves(capsys):
    """bench --policy times a memory policy beside the MLP and says where the time goes: the networks'
    GFLOP per iteration, and the ratio those leave at the machine's matrix-product rate."""
    args = ["bench", "--policy", "huwo", "--memory-dim", "64", "--blocks", "2"]  # the report's sizes
    assert main([*args, "--num-envs", "16", "--seconds", "0.2", "--iterations", "2", "--json"]) == 0
    res = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert res["update_gflop_per_it"] > res["mlp_update_gflop_per_it"] > 0
    assert res["rollout_gflop_per_it"] > res["mlp_rollout_gflop_per_it"] > 0
    assert res["sgemm_gflops"] > 1 and 0 < res["ratio_ceiling_at_sgemm_rate"] < 1
    assert res["policy_train_ratio"] == pytest.approx(res["train_sps"] / res["mlp_train_sps"])


def test_eval_on_a_terrain_type_and_level_reports_them(tiny_run):
    r = run(
        "eval",
        "--run-dir",
        str(tiny_run),
        "--seconds",
        "1",
        "--num-envs",
        "4",
        "--terrain",
        "stairs_down",
        "--level",
        "3",
        "--dr",
        "--json",
    )
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout.strip().splitlines()[-1])
    assert res["terrain"] == "stairs_down" and res["level"] == 3 and res["dr"] is True
    assert EVAL_KEYS <= set(res)
    # worlds start on the peak of the stairs down: whatever they do, the ground under them never rises
    assert res["climbed_m"] == 0.0 and 0.0 <= res["walked_m"] < 2.0, res


def test_eval_randomizes_only_when_asked_also_for_a_run_trained_with_dr(tmp_path):
    from leglab.core.config import EnvCfg
    from leglab.policies.evaluate import EvalCommand, evaluate, fixed_command_env

    d = tmp_path / "dr"
    assert main(["train", "--num-envs", "8", "--iterations", "1", "--dr", "--run-dir", str(d)]) == 0
    assert json.loads((d / "config.json").read_text())["env"]["dr"]["enabled"] is True
    plain, _, _ = fixed_command_env(d, EvalCommand(vx=0.5), num_envs=2, seconds=0.5)
    randomized, _, _ = fixed_command_env(d, EvalCommand(vx=0.5, dr=True), num_envs=2, seconds=0.5)
    # the plain task's ground friction, not the drawn range (`--no-dr` was ignored before: DR stayed on)
    assert plain.friction_range == tuple(EnvCfg().friction) and not plain.cfg.dr.enabled
    assert randomized.friction_range == tuple(randomized.cfg.dr.friction) != plain.friction_range
    assert evaluate(d, EvalCommand(vx=0.5), seconds=0.5, num_envs=2)["dr"] is False
    # an oracle's actor reads the drawn values: without them it cannot act, and says so
    o = tmp_path / "oracle"
    assert main([*"train --policy oracle --num-envs 8 --iterations 1 --dr".split(), "--run-dir", str(o)]) == 0
    with pytest.raises(ValueError, match="oracle reads domain randomization.*--dr"):
        fixed_command_env(o, EvalCommand(vx=0.5), num_envs=2, seconds=0.5)
    assert evaluate(o, EvalCommand(vx=0.5, dr=True), seconds=0.5, num_envs=2)["dr"] is True


@pytest.mark.slow
def test_bench_terrain_measures_the_grid_against_its_own_limit(capsys):
    args = ["bench", "--terrain", "--num-envs", "32", "--seconds", "0.5", "--iterations", "1", "--json"]
    assert main(args) == 0
    res = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    for key in (
        "terrain_limit_sps",
        "terrain_env_sps",
        "terrain_train_sps",
        "dr_fields_limit_sps",
        "dr_env_sps",
    ):
        assert res[key] > 0, key
    assert res["limit_sps"] > 0 and res["terrain_env_ratio"] == pytest.approx(
        res["terrain_env_sps"] / res["terrain_limit_sps"]
    )


@pytest.mark.slow
@pytest.mark.long
def test_report_terrain_quick_writes_its_tables_and_the_level_curve(tmp_path):
    from leglab.policies.checkpoints import latest_checkpoint

    out, runs = tmp_path / "terrain", tmp_path / "runs"
    assert (
        main(["report", "terrain", "--quick", "--num-envs", "64", "--out", str(out), "--runs", str(runs)])
        == 0
    )
    s = json.loads((out / "summary.json").read_text())
    assert set(s["per_terrain"]) == {
        "flat",
        "slope_up",
        "slope_down",
        "rough",
        "stairs_up",
        "stairs_down",
        "obstacles",
        "waves",
        "gravel",
        "stones",
    }
    assert all(set(v) == {"0", "9"} for v in s["per_terrain"].values())
    assert len(s["mean_level_by_steps"]) == 6 and s["mean_level_by_steps"][-1][0] == s["env_steps"]
    assert (out / "levels.png").stat().st_size > 10_000
    text = (out / "README.md").read_text()
    assert "| stairs_up |" in text and "not reached" in text
    # the report's policy sees the ground around it (seed 003's observation holds terrain samples)
    assert json.loads((runs / "inl_trot_grid_dr_map_s0" / "config.json").read_text())["env"]["height_map"]
    assert "height map of the ground around its trunk" in text
    # a second call reuses the run and its evaluations (kept per checkpoint): no training, the same tables
    run = runs / "inl_trot_grid_dr_map_s0"
    evals = json.loads((run / "evals.json").read_text())
    last = latest_checkpoint(run).name
    assert len(evals) == 20 and all(k.startswith(f"{last}/") for k in evals), list(evals)[:3]
    written = (run / "evals.json").stat().st_mtime_ns
    assert (
        main(["report", "terrain", "--quick", "--num-envs", "64", "--out", str(out), "--runs", str(runs)])
        == 0
    )
    again = json.loads((out / "summary.json").read_text())
    assert again["train_wall_s_this_call"] == 0.0 and again["per_terrain"] == s["per_terrain"]
    assert (run / "evals.json").stat().st_mtime_ns == written, "the second call evaluated again"


def test_hidden_dims_set_the_networks_widths_and_a_played_run_rebuilds_them(tmp_path, capsys):
    import torch

    from leglab.policies.checkpoints import latest_checkpoint
    from leglab.policies.evaluate import EvalCommand, evaluate

    d = tmp_path / "wide"
    args = ["train", "--num-envs", "16", "--iterations", "1", "--run-dir", str(d), "--no-record"]
    assert main([*args, "--hidden-dims", "64", "32"]) == 0
    assert json.loads((d / "config.json").read_text())["ppo"]["hidden_dims"] == [64, 32]
    weights = torch.load(latest_checkpoint(d), weights_only=True)["actor_state_dict"]
    widths = [w.shape[0] for k, w in weights.items() if k.endswith("weight") and w.ndim == 2]
    assert widths[:2] == [64, 32], widths
    assert evaluate(d, EvalCommand(vx=0.5), seconds=0.5, num_envs=2)["survival"] >= 0.0  # loads at its widths
    for bad in (["0", "32"], ["-4"]):
        capsys.readouterr()
        assert main([*args, "--hidden-dims", *bad]) != 0
        assert "--hidden-dims takes one or more positive widths" in capsys.readouterr().err
    assert main([*args, "--hidden-dims", "64", "--policy", "huwo"]) != 0  # a transformer has no such layers
    assert "huwo is sized by --memory-dim" in capsys.readouterr().err


def test_set_reaches_config_fields_no_flag_names_and_the_run_records_them(tmp_path):
    from leglab.app.train_cmd import Train

    sets = (
        "env.commands.gait_change_share=0.5",
        "env.commands.gait_changes_from_steps=17000000",
        'env.action.gait_strides={"pace": 1.5}',
        "env.commands.vx=[0, 1]",
        "ppo.num_mini_batches=8",
    )
    task = Train(gaits=("trot", "pace"), set=sets)
    cfg, ppo = task.env_cfg(), task.ppo_cfg()
    assert cfg.commands.gait_change_share == 0.5 and cfg.commands.gait_changes_from_steps == 17_000_000
    assert cfg.action.gait_strides == {"pace": 1.5} and cfg.commands.vx == (0.0, 1.0)
    assert ppo.num_mini_batches == 8 and Train(gaits=("trot", "pace")).ppo_cfg().num_mini_batches == 4
    d = tmp_path / "set"
    args = ["train", "--gaits", "trot", "pace", "--num-envs", "8", "--iterations", "1", "--no-record"]
    assert main([*args, "--run-dir", str(d), "--set", *sets]) == 0
    saved = json.loads((d / "config.json").read_text())
    assert saved["env"]["commands"]["gait_change_share"] == 0.5 and saved["ppo"]["num_mini_batches"] == 8
    assert saved["env"]["action"]["gait_strides"] == {"pace": 1.5}
