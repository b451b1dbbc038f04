"""The terrain types, the grid in MuJoCo, and the faults a terrain can cause."""

import mujoco
import numpy as np
import pytest
import torch

from leglab.core.config import EnvCfg
from leglab.core.env import VelocityEnv
from leglab.core.sensing import MAP_OFFSETS
from leglab.core.terrain import TYPES, GridCfg, TerrainGrid, check_terrain
from leglab.core.terrain import types as T

PLANE = """
<mujoco>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 0.05"/>
    <body name="ball" pos="0 0 0.5"><freejoint/><geom type="sphere" size="0.05" mass="1"/></body>
  </worldbody>
</mujoco>
"""
SMALL = dict(rows=10, cols=1, tile_m=8.0, border_m=1.0)


def one_tile(kind: str, level: int, **kw) -> TerrainGrid:
    cfg = GridCfg(**(SMALL | kw))
    return TerrainGrid(cfg, [kind], np.full((1, 1), level), cfg.rows)


def compiled(grid: TerrainGrid) -> tuple[mujoco.MjModel, mujoco.MjData]:
    spec = mujoco.MjSpec.from_string(PLANE)
    grid.apply(spec)
    m = spec.compile()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    return m, d


def ray_down(m, d, x: float, y: float) -> float:
    """The ground's height under (x, y), found by MuJoCo's own ray cast from above."""
    geomid = np.zeros(1, np.int32)
    dist = mujoco.mj_ray(m, d, np.array([x, y, 5.0]), np.array([0, 0, -1.0]), None, 1, -1, geomid)
    return 5.0 - dist


@pytest.mark.parametrize("kind", list(TYPES))
@pytest.mark.parametrize("level", [0, 9])
def test_each_type_keeps_its_heights_in_range_at_both_ends(kind, level):
    g = one_tile(kind, level)
    tile = g.surface[
        g.ys.searchsorted(-3.9) : g.ys.searchsorted(3.9), g.xs.searchsorted(-3.9) : g.xs.searchsorted(3.9)
    ]
    d = level / 9
    lo, hi = float(tile.min()), float(tile.max())
    assert abs(g.centres[0, 0, 2] - g.height_at(np.zeros((1, 2)))[0]) < 1e-9
    if kind == "flat":
        assert lo == hi == 0.0
    elif kind in ("slope_up", "slope_down"):
        rise = T.lerp(T.SLOPE, d) * (4.0 - T.PLATFORM_HALF_M)
        assert (hi - lo) == pytest.approx(rise, abs=0.05)
    elif kind == "rough":
        assert lo == 0.0 and T.lerp(T.ROUGH_M, d) * 0.95 < hi <= T.lerp(T.ROUGH_M, d)
    elif kind in ("stairs_up", "stairs_down"):
        step = T.lerp(T.STEP_M, d)
        levels = np.unique(np.round(tile / step, 6))
        assert np.allclose(levels, np.round(levels))  # every tread is a whole number of steps
        assert len(levels) == T._steps(8.0) + 1
    elif kind == "obstacles":
        top = T.lerp(T.OBSTACLE_M, d)
        assert lo == 0.0 and 0.5 * top <= hi <= top + 1e-9
    elif kind == "waves":
        amp = T.lerp(T.WAVE_M, d)
        assert -amp - 1e-9 <= lo and hi <= amp + 1e-9 and (amp == 0 or hi > 0.9 * amp)
    elif kind == "gravel":
        assert lo == 0.0 and 0.5 * T.lerp(T.GRAVEL_M, d) < hi <= T.lerp(T.GRAVEL_M, d)
    elif kind == "stones":  # level 0's 5 cm gaps are narrower than a cell: they close in the heightfield
        assert hi == 0.0 and lo == (0.0 if level == 0 else -T.STONE_PIT_M)


@pytest.mark.parametrize("boxes", [False, True])
def test_stairs_have_the_step_height_asked_for_in_mujoco(boxes):
    for kind, sign in (("stairs_down", -1), ("stairs_up", 1)):
        g = one_tile(kind, 9, boxes=boxes)
        m, d = compiled(g)
        assert (m.ngeom > 2) == boxes  # boxes only where asked for
        # walking out from the centre along +x, tread by tread
        first = T.PLATFORM_HALF_M + (4.0 - T.PLATFORM_HALF_M) % T.STEP_WIDTH_M
        xs = first + T.STEP_WIDTH_M * (np.arange(4) + 0.5)
        z = np.array([ray_down(m, d, x, 0.3) for x in xs])
        np.testing.assert_allclose(np.diff(z), sign * T.STEP_M[1], atol=1e-3)


def test_a_ball_rests_on_an_obstacle_box():
    g = one_tile("obstacles", 9, boxes=True)
    m, d = compiled(g)
    bx, by, _, top, _, _ = g.boxes[0]
    d.qpos[:3] = bx, by, top + 0.3
    for _ in range(400):
        mujoco.mj_step(m, d)
    assert d.qpos[2] == pytest.approx(top + 0.05, abs=0.01)


def test_grid_columns_follow_the_proportions_and_rows_the_levels():
    cfg = GridCfg(rows=4, cols=10, proportions={"flat": 1, "stairs_up": 3, "waves": 1}, tile_m=4.0)
    assert cfg.columns() == [
        "flat",
        "flat",
        "stairs_up",
        "stairs_up",
        "stairs_up",
        "stairs_up",
        "stairs_up",
        "stairs_up",
        "waves",
        "waves",
    ]
    g = TerrainGrid.curriculum(cfg)
    assert g.size.tolist() == [4 * 4 + 20, 10 * 4 + 20]
    assert np.array_equal(g.tile_levels[:, 3], np.arange(4))
    # the pits of stairs_up deepen with the level, each centre on its platform
    assert np.all(np.diff(g.centres[:, 3, 2]) < 0) and np.all(g.centres[:, 0, 2] == 0)


@pytest.mark.parametrize(
    "kw, field",
    [
        ({"tile_m": -1.0}, "grid.tile_m"),
        ({"rows": 0}, "grid.rows"),
        ({"proportions": {"flat": 0.0}}, "sum to zero"),
        ({"proportions": {"lava": 1.0}}, "valid types: flat, slope_up"),
        ({"tile_m": 1.0}, "grid.tile_m"),
        ({"border_m": -2}, "grid.border_m"),
        ({"fine_cell_m": 0.03}, "grid.fine_cell_m"),
        ({"fine_types": ("lava",)}, "valid types: flat, slope_up"),
    ],
)
def test_unbuildable_grids_are_one_line_errors_naming_the_field(kw, field):
    with pytest.raises(ValueError, match=field) as e:
        EnvCfg(terrain="grid", grid=GridCfg(**kw)).validate()
    assert "\n" not in str(e.value)


def test_unknown_terrain_and_misplaced_levels_are_clear_errors():
    with pytest.raises(ValueError, match="valid terrains: flat, rock, moss, snow, sand, rough, slope_up"):
        check_terrain("lava")
    with pytest.raises(ValueError, match="--level applies to a terrain type"):
        check_terrain("moss", 3)
    with pytest.raises(ValueError, match="terrain_level must be in 0..9"):
        EnvCfg(terrain="stairs_up", terrain_level=10).validate()


def test_worlds_start_on_their_tiles_and_stand_there():
    env = VelocityEnv(EnvCfg(num_envs=20, terrain="grid", grid=GridCfg(cols=10), seed=3))
    lv = env.levels
    assert np.allclose(env.ground.origin, lv.origins(np.arange(20)))
    assert np.all(np.abs(env.sim.qpos[:, :2] - env.ground.origin[:, :2]) <= 0.3 + 1e-9)
    env.command.hold({"vx": 0.0, "vy": 0.0, "yaw": 0.0})
    for _ in range(50):
        env.step(torch.zeros(20, 12))
    # standing on their platforms at the tiles' heights, whatever the level
    assert np.all(np.abs(env.height - env.robot.base_height) < 0.1)
    assert env.unstable_count == 0 and env.ground.faults_total == 0


def test_the_grid_trains_with_a_height_term_that_flat_ground_does_not():
    from leglab.core import rewards
    from leglab.core.state import TaskState

    crouched = TaskState.blank(2, height=np.array([0.27, 0.17], np.float32), base_height=0.27)
    term = rewards.get_term("base_height_l2")(crouched)
    assert term[0] == pytest.approx(0.0) and term[1] == pytest.approx(0.01, rel=1e-3)
    grid = VelocityEnv(EnvCfg(num_envs=4, terrain="grid", grid=GridCfg(cols=10)))
    flat = VelocityEnv(EnvCfg(num_envs=4))
    weight = {t.name: t.weights[0] for t in grid.reward_terms}["base_height_l2"]
    assert weight == pytest.approx(EnvCfg().rewards.grid_weights["base_height_l2"] * grid.dt) and weight < 0
    assert "base_height_l2" not in {t.name for t in flat.reward_terms}
    # it reads the height above the tile, not above the origin: on a raised tile a standing trunk costs little
    grid.command.hold({"vx": 0.0, "vy": 0.0, "yaw": 0.0})
    for _ in range(25):
        grid.step(torch.zeros(4, 12))
    assert np.abs(grid.ground.origin[:, 2]).max() > 0.3
    assert np.all(np.abs(grid.last_rewards["base_height_l2"]) < 0.01 * abs(weight))


def test_a_world_that_falls_through_the_ground_resets_and_is_counted():
    env = VelocityEnv(EnvCfg(num_envs=4, terrain="stairs_down", terrain_level=5))
    env.command.hold({"vx": 0.0, "vy": 0.0, "yaw": 0.0})
    env.step(torch.zeros(4, 12))
    qpos = env.sim.qpos.copy()
    qpos[1, 2] -= 2.0  # under the heightfield
    env.sim.set_state(np.array([1]), qpos[1:2], np.zeros((1, env.sim.model.nv)))
    env.step(torch.zeros(4, 12))
    assert env.ground.faults_total == 1 and env.terminated[1] and not env.terminated[[0, 2, 3]].any()
    assert np.isfinite(env.sim.qpos).all() and env.height[1] > 0.2  # back on its platform
    assert env.unstable_count == 1


def test_single_type_terrain_puts_every_world_on_the_centre_tile():
    env = VelocityEnv(EnvCfg(num_envs=6, terrain="slope_down", terrain_level=9))
    assert env.levels is None and env.grid.tile_levels.shape == (5, 5)
    centre = env.grid.centres[2, 2]
    assert np.allclose(env.ground.origin, centre) and centre[2] == pytest.approx(0.4 * 3.0)
    assert np.all(env.sim.qpos[:, 2] > centre[2] + 0.2)


def test_old_rough_preset_is_the_rough_type_at_level_zero():
    from leglab.core.terrain import get_terrain

    preset = get_terrain("rough").heights()
    tile = one_tile("rough", 0).surface
    assert preset.max() <= 0.02 and tile.max() <= 0.02
    assert preset.max() > 0.019 and tile.max() > 0.019
    assert EnvCfg(terrain="rough").terrain_level is None  # old runs: the preset


@pytest.mark.parametrize("level", [4, 9])
def test_stepping_stones_lie_one_gap_apart_from_the_platform_on(level):
    g = one_tile("stones", level, boxes=True)
    m, d = compiled(g)
    stone, gap = T.lerp(T.STONE_M, level / 9), T.lerp(T.GAP_M, level / 9)
    platform = stone + gap + stone / 2
    for k in range(2):  # the gap after the platform, then after the first ring of stones
        edge = platform + k * (stone + gap)
        assert ray_down(m, d, edge - 0.02, 0.0) == pytest.approx(0.0, abs=1e-6)
        assert ray_down(m, d, edge + gap / 2, 0.0) == pytest.approx(-T.STONE_PIT_M, abs=1e-6)
        assert ray_down(m, d, edge + gap + 0.02, 0.0) == pytest.approx(0.0, abs=1e-6)


@pytest.mark.parametrize("level", [0, 1, 2, 3, 9])
def test_stepping_stones_open_the_gap_asked_for_in_the_default_heightfield(level):
    # the 0.1 m heightfield opened none at levels 0-1 and 0.2 m at levels 2-3; the stones' own 2.5 cm one
    # opens each within two of its cells (the half-cell the stones grow by, on each side)
    g = one_tile("stones", level)
    assert len(g.boxes) == 0 and len(g.fine) == 1
    m, d = compiled(g)
    stone, gap = T.lerp(T.STONE_M, level / 9), T.lerp(T.GAP_M, level / 9)
    platform = stone + gap + stone / 2
    xs = np.arange(platform - 0.1, platform + 2 * (stone + gap), 0.002)
    z = np.array([ray_down(m, d, x, 0.013) for x in xs])
    low = z < -T.STONE_PIT_M / 2  # deeper than half the pit: a foot falls in
    edges = np.diff(low.astype(int))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    widths = (stops - starts) * 0.002
    assert len(widths) == 2, widths  # the gap after the platform, then after the first ring
    assert np.all(widths > gap - 2 * g.cfg.fine_cell_m - 0.003) and np.all(widths < gap + 0.003), widths
    assert z.max() == pytest.approx(0.0, abs=1e-6) and z.min() == pytest.approx(-T.STONE_PIT_M, abs=0.03)


def test_a_ball_falls_into_a_stones_gap_and_rests_on_a_stone():
    g = one_tile("stones", 9)
    stone, gap = T.lerp(T.STONE_M, 1.0), T.lerp(T.GAP_M, 1.0)
    edge = stone + gap + stone / 2  # the platform's edge
    ends = []
    for x in (edge + gap / 2, edge + gap + stone / 2):  # over the gap, over the first ring's stone
        spec = mujoco.MjSpec.from_string(PLANE)
        g.apply(spec)
        spec.body("ball").pos = [x, 0.0, 0.3]
        m = spec.compile()
        d = mujoco.MjData(m)
        mujoco.mj_step(m, d, nstep=500)
        ends.append(d.qpos[2])
    assert ends[0] < -0.3 and ends[1] == pytest.approx(0.05, abs=0.01)


def test_a_fine_heightfield_leaves_the_next_columns_ground_as_it_drew_it():
    # rough's edge vertices are random bumps, not 0: the stones' fine field must stop where rough's tiles start
    cfg = GridCfg(rows=2, cols=2, proportions={"stones": 1, "rough": 1}, tile_m=4.0, border_m=1.0)
    levels = np.repeat(np.arange(2)[:, None], 2, axis=1)
    fine, coarse = (
        TerrainGrid(GridCfg(**(vars(cfg) | kw)), ["stones", "rough"], levels, 2)
        for kw in ({}, {"fine_types": ()})
    )
    rough = slice(np.searchsorted(fine.ys, coarse.centres[0, 1, 1] - 2.0 - 1e-9), None)
    assert np.abs(coarse.heights[rough, :]).max() > 0.01
    np.testing.assert_array_equal(fine.heights[rough, :], coarse.heights[rough, :])
    np.testing.assert_array_equal(fine.surface[rough, :], coarse.surface[rough, :])


@pytest.mark.parametrize("level", [0, 1, 3])
def test_the_height_map_sees_every_narrow_stones_crack_that_the_surface_alone_misses(level):
    # along the tile's centre line: every crack a foot could fall into (deeper than half the pit in the fine
    # field) shows within half a coarse cell in `sensed`; `surface` reads only the vertices that fall in one
    g = one_tile("stones", level)
    f = g.fine[0]
    row = np.argmin(np.abs(f.ys - g.centres[0, 0, 1]))
    deep = f.heights[row] < -T.STONE_PIT_M / 2
    starts = np.flatnonzero(np.diff(deep.astype(int)) == 1) + 1
    stops = np.flatnonzero(np.diff(deep.astype(int)) == -1) + 1
    cracks = [(f.xs[a], f.xs[b - 1]) for a, b in zip(starts, stops, strict=True)]
    assert len(cracks) >= 6, cracks
    centre = np.full(len(g.xs), g.centres[0, 0, 1])
    xy = np.stack([g.xs, centre], axis=-1)
    sensed, surface = g.height_at(xy, sensed=True), g.height_at(xy)
    cell = g.cfg.cell_m

    def seen(z, lo, hi):
        near = (g.xs >= lo - cell / 2 - 1e-9) & (g.xs <= hi + cell / 2 + 1e-9)
        return bool((z[near] < -T.STONE_PIT_M / 2).any())

    assert all(seen(sensed, lo, hi) for lo, hi in cracks)
    if level == 0:  # 5 cm cracks: most lie between two vertices (from level 3, 0.17 m, each holds one)
        assert sum(seen(surface, lo, hi) for lo, hi in cracks) < len(cracks) / 2
    # on the stones themselves, away from any crack, the map reads the stones' top
    dist = np.min([np.maximum.reduce([lo - g.xs, g.xs - hi, 0 * g.xs]) for lo, hi in cracks], axis=0)
    on = (dist > cell) & (np.abs(g.xs - g.centres[0, 0, 0]) < g.cfg.tile_m / 2 - cell)
    assert np.abs(sensed[on]).max() < 1e-9
    # off, the height map reads the surface
    off = TerrainGrid(
        GridCfg(**(vars(g.cfg) | {"sense_min": False})), ["stones"], np.full((1, 1), level), g.num_levels
    )
    np.testing.assert_array_equal(off.sensed, off.surface)
    # the page (0.1 m) and a recording (0.2 m) draw the cracks too: reading the surface, level 0 drew none
    for cell in (0.1, 0.2):
        drawn, without = (grid.tile_mesh(0, 0, cell)[0][:, 2] < -T.STONE_PIT_M / 2 for grid in (g, off))
        assert drawn.sum() > 1.5 * without.sum() and drawn.sum() > 0
        if level == 0:
            assert without.sum() == 0


def test_a_perceptive_policy_sees_the_stairs_ahead_in_its_heading_frame():
    blind = VelocityEnv(EnvCfg(num_envs=1, terrain="stairs_up", terrain_level=9))
    assert "height_map" not in blind.actor_obs.slices
    env = VelocityEnv(EnvCfg(num_envs=2, terrain="stairs_up", terrain_level=9, height_map=True))
    assert env.actor_obs.dim == blind.actor_obs.dim + len(MAP_OFFSETS)
    qpos, qvel = env.sim.qpos.copy(), env.sim.qvel.copy()
    # both trunks on the first tread beyond the platform's edge, world 0 facing +x, world 1 facing +y
    qpos[:, 0] += T.PLATFORM_HALF_M + 0.5
    qpos[0, 3:7] = 1.0, 0.0, 0.0, 0.0
    qpos[1, 3:7] = np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)
    env.sim.set_state(np.arange(2), qpos, qvel)
    seen = env.observe_now()["actor"][:, env.actor_obs.slice("height_map")].numpy() / 5.0
    for w, (c, s) in enumerate(((1.0, 0.0), (0.0, 1.0))):
        dx, dy = MAP_OFFSETS.T
        points = qpos[w, :2] + np.stack([c * dx - s * dy, s * dx + c * dy], axis=-1)
        ground = env.grid.height_at(points, sensed=True)
        expect = np.clip(qpos[w, 2] - ground - env.robot.base_height, -1, 1)
        np.testing.assert_allclose(seen[w], expect, atol=1e-5)
    # world 0 looks up the stairs (+x): the treads ahead stand a step (0.2 m at level 9) above the ones behind
    ahead = seen[0].reshape(14, 9)
    assert ahead[0].mean() - ahead[-1].mean() > T.STEP_M[1] - 0.01
    # world 1 looks along the tread (+y in the world, its left is −x, down the stairs)
    assert np.ptp(seen[1].reshape(14, 9)[:, 4]) < 1e-6, "along one tread the ground is level"
