"""The level curriculum's rule and its fixes, with hand-set distances on a real grid."""

import numpy as np
import pytest

from leglab.core.commands import VelocityCommand
from leglab.core.config import EnvCfg
from leglab.core.ground import Ground, to_world
from leglab.core.terrain import GridCfg, TerrainGrid
from leglab.core.terrain.levels import LevelCfg, LevelCurriculum

GRID = TerrainGrid.curriculum(GridCfg(rows=10, cols=2, proportions={"flat": 1, "waves": 1}, tile_m=8.0))


def curriculum(cfg: LevelCfg, n: int = 4, seed: int = 0) -> LevelCurriculum:
    lv = LevelCurriculum(cfg, GRID, n, np.random.default_rng(seed))
    lv.level[:] = 4
    return lv


def judge(lv, walked, commanded, timed_out=None, err=None):
    n = len(walked)
    ids = np.arange(n)
    timed_out = np.zeros(n, bool) if timed_out is None else np.asarray(timed_out)
    err = np.zeros(n) if err is None else np.asarray(err, float)
    lv.update(ids, np.asarray(walked, float), np.asarray(commanded, float), timed_out, err)
    return lv.level.copy()


def test_standard_rule_promotes_demotes_and_keeps():
    lv = curriculum(LevelCfg())
    # past half a tile (4 m); short of half the commanded 10 m; in between; standing still as told
    levels = judge(lv, walked=[4.1, 1.0, 3.0, 0.0], commanded=[10.0, 10.0, 5.0, 0.0])
    assert levels.tolist() == [5, 3, 4, 4]
    ev = lv.take_events()
    assert (ev.promoted, ev.demoted, ev.stayed, ev.demoted_fell) == (1, 1, 2, 1)
    assert lv.take_events().promoted == 0  # taken


def test_worlds_start_at_their_tiles_centres_one_of_each_type_first():
    grid = TerrainGrid.curriculum(GridCfg(rows=3, cols=5, proportions={"flat": 3, "waves": 2}, tile_m=4.0))
    assert grid.columns == ["flat"] * 3 + ["waves"] * 2
    lv = LevelCurriculum(LevelCfg(start_max_level=1), grid, 7, np.random.default_rng(0))
    assert lv.col.tolist() == [0, 3, 1, 4, 2, 0, 3] and lv.level.max() <= 1
    assert np.allclose(lv.origins(np.arange(7)), grid.centres[lv.level, lv.col])


def test_the_commanded_distance_is_the_last_command_unless_integrated():
    # told to walk slowly (0.1 m/s for 19 s: 1.9 m), then 1 m/s for the last second; it walked 1.8 m
    cmd_dist, last, lived = np.array([2.9]), np.array([[1.0, 0.0]]), np.array([20.0])
    std = curriculum(LevelCfg(), n=1)
    asked = std.commanded(cmd_dist, last, lived, 20.0)
    assert asked[0] == pytest.approx(20.0)
    assert judge(std, [1.8], asked).tolist() == [3]  # demoted by the last second's command
    fair = curriculum(LevelCfg(integrate_command=True), n=1)
    asked = fair.commanded(cmd_dist, last, lived, 20.0)
    assert asked[0] == pytest.approx(2.9)
    assert judge(fair, [1.8], asked).tolist() == [4]  # it did what it was told
    # a fall still answers for the rest of the episode at the last command
    fell = fair.commanded(np.array([1.0]), np.array([[0.5, 0.0]]), np.array([4.0]), 20.0)
    assert fell[0] == pytest.approx(1.0 + 0.5 * 16.0)


def test_a_command_that_turns_back_asks_for_its_displacement_not_its_path():
    # 10 s at 0.5 m/s along +x, then a new heading: 10 s at 0.5 m/s back along -x. A robot that tracked it
    # ends 0.3 m from its start; one told to go straight for 20 s and that did the same is short
    dt, steps = 0.02, 1000
    yaw = np.where(np.arange(steps) < steps // 2, 0.0, np.pi)
    cmd = np.tile([[0.5, 0.0]], (steps, 1))
    disp = to_world(cmd, yaw).sum(axis=0, keepdims=True) * dt
    assert np.linalg.norm(disp) == pytest.approx(0.0, abs=1e-6)
    path = np.array([10.0, 10.0])
    cmd_disp = np.stack([disp[0], [10.0, 0.0]])  # the second world's command went straight
    last, lived = np.array([[0.5, 0.0], [0.5, 0.0]]), np.array([20.0, 20.0])
    last_world = to_world(last, np.array([np.pi, 0.0]))
    path_rule = curriculum(LevelCfg(integrate_command=True), n=2)
    asked = path_rule.commanded(path, last, lived, 20.0, cmd_disp, last_world)
    assert asked.tolist() == pytest.approx([10.0, 10.0])
    assert judge(path_rule, [0.3, 0.3], asked).tolist() == [3, 3]  # the tracker is demoted with the other
    disp_rule = curriculum(LevelCfg(command_displacement=True), n=2)
    asked = disp_rule.commanded(path, last, lived, 20.0, cmd_disp, last_world)
    assert asked.tolist() == pytest.approx([0.0, 10.0], abs=1e-6)
    assert judge(disp_rule, [0.3, 0.3], asked).tolist() == [4, 3]  # it did what it was told
    # a fall after the first 10 s answers for the rest at its last command, in the world frame
    fell = disp_rule.commanded(path[:1], last[:1], np.array([10.0]), 20.0, np.array([[5.0, 0.0]]), last[:1])
    assert fell[0] == pytest.approx(10.0)
    assert LevelCfg.fair().command_displacement
    with pytest.raises(ValueError, match="displacement"):
        disp_rule.commanded(path, last, lived, 20.0)


def test_a_timeout_that_tracked_well_is_never_demoted_when_spared():
    # turning on the spot as told: little ground covered, commands tracked within 0.1 m/s
    kw = dict(
        walked=[0.5, 0.5, 0.5], commanded=[6.0, 6.0, 6.0], timed_out=[True, True, False], err=[0.1, 0.6, 0.1]
    )
    assert judge(curriculum(LevelCfg(), n=3), **kw).tolist() == [3, 3, 3]
    spare = curriculum(LevelCfg(spare_tracked_timeouts=True), n=3)
    assert judge(spare, **kw).tolist() == [4, 3, 3]  # a poor tracker and a fall are still demoted
    assert spare.take_events().spared == 1


def test_a_world_past_the_top_level_is_reassigned():
    lv = curriculum(LevelCfg(), n=2)
    lv.level[:] = 9
    levels = judge(lv, walked=[5.0, 0.5], commanded=[4.0, 4.0])
    assert levels[1] == 8 and 0 <= levels[0] <= 9 and lv.take_events().reassigned == 1


def settle(cfg: LevelCfg, rounds: int = 60, n: int = 200) -> np.ndarray:
    """Every world masters every level: each episode promotes it. What does reassignment make of levels?"""
    lv = LevelCurriculum(cfg, GRID, n, np.random.default_rng(1))
    lv.level[:] = 9
    for _ in range(rounds):
        judge(lv, walked=np.full(n, 5.0), commanded=np.full(n, 5.0))
    return lv.level


def test_histogram_reassignment_does_not_pull_levels_to_the_middle():
    uniform = settle(LevelCfg())
    kept = settle(LevelCfg(reassign="histogram"))
    pure = settle(LevelCfg(reassign="histogram", reassign_uniform_share=0.0))
    # uniform reassignment alone spreads worlds that master everything back over all levels
    assert 3.5 < uniform.mean() < 6.5
    # drawn from the levels worlds hold, they stay at the top; a 10 % uniform share keeps some low
    assert np.all(pure == 9)
    assert kept.mean() > uniform.mean() + 1.0 and np.bincount(kept, minlength=10)[:3].sum() > 0


def test_histogram_is_reported_per_type():
    lv = curriculum(LevelCfg(), n=4)
    lv.level[:] = [0, 9, 9, 3]
    h = lv.histogram()
    assert list(h) == ["flat", "waves"]
    assert h["flat"][0] == 1 and h["flat"][9] == 1 and h["waves"][9] == 1 and h["waves"][3] == 1
    assert lv.mean_level_by_type() == {"flat": 4.5, "waves": 6.0}


def test_unknown_reassignment_lists_the_valid_ones():
    with pytest.raises(ValueError, match="valid: uniform, histogram"):
        LevelCfg(reassign="random").validate()


def test_heading_commands_steer_the_yaw_rate_to_a_drawn_heading():
    import torch

    from leglab.core.config import EnvCfg
    from leglab.core.env import VelocityEnv

    grid = GridCfg(rows=2, cols=2, proportions={"flat": 1}, tile_m=8.0)
    env = VelocityEnv(EnvCfg(num_envs=16, terrain="grid", grid=grid, seed=2))
    c = env.command
    assert c.heading_mode and not VelocityEnv(EnvCfg(num_envs=2)).command.heading_mode
    env.step(torch.zeros(16, 12))
    s = c.steering
    err = np.angle(np.exp(1j * (c.heading - env.yaw)))
    # the command turns each steering world towards its heading (and a standing world stays still)
    assert s.sum() >= 10
    np.testing.assert_allclose(c.cmd[s, 2], np.clip(0.5 * err[s], -1.0, 1.0), atol=0.06)
    assert np.all(c.cmd[~s, :2] == 0)


def test_the_path_rule_demotes_a_perfect_tracker_of_heading_commands():
    # the grid's own heading commands, followed exactly for a 20 s episode: the velocity is the command and
    # the heading turns at the commanded yaw rate; a world's judge then sees where the commands led it
    n, dt = 2000, 0.02
    demoted = {}
    for rule in (
        LevelCfg(integrate_command=True),
        LevelCfg(integrate_command=True, command_displacement=True),
    ):
        cfg = EnvCfg(terrain="grid", num_envs=n, curriculum=rule)
        ground = Ground(cfg, np.random.default_rng(0))
        command = VelocityCommand(cfg.commands, n, "trot", ("trot",), np.random.default_rng(1))
        command.heading_mode = True
        ids = np.arange(n)
        command.sample(ids)
        yaw = np.random.default_rng(2).uniform(-np.pi, np.pi, n)
        xy = ground.origin[:, :2].copy()
        for _ in range(int(cfg.episode_s / dt)):
            command.tick(dt)
            command.steer(yaw)
            yaw = yaw + command.cmd[:, 2] * dt
            ground.track(command.cmd, command.cmd, yaw, dt)
            xy += to_world(command.cmd[:, :2], yaw) * dt
        ground.levels.level[:] = 4
        ground.judge(ids, xy, command.cmd[:, :2], yaw, np.full(n, cfg.episode_s), np.ones(n, bool), dt)
        events = ground.levels.take_events()
        assert events.spared == 0  # no sparing here: the rule alone decides
        demoted[rule.command_displacement] = events.demoted
    assert demoted[True] == 0
    assert demoted[False] > 0.05 * n  # about 12 %: commands that turn back, followed exactly
