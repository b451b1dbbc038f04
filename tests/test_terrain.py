import mujoco
import numpy as np
import pytest
import torch

from leglab.core.config import EnvCfg
from leglab.core.env import VelocityEnv
from leglab.core.terrain import TERRAINS, TerrainCfg, apply_terrain, get_terrain

PLANE = """
<mujoco>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 0.05"/>
    <body pos="0 0 0.5"><freejoint/><geom type="sphere" size="0.05" mass="1"/></body>
  </worldbody>
</mujoco>
"""


def test_seed001_test_terrains_have_their_numbers():
    for name in ("rock", "moss", "snow", "sand"):
        t = get_terrain(name)
        assert t.friction is not None
    assert get_terrain("rock").friction > get_terrain("moss").friction  # high vs low friction, both rough
    assert get_terrain("rock").roughness_cm > 0 and get_terrain("moss").roughness_cm > 0
    assert get_terrain("snow").roughness_cm == 0 and get_terrain("sand").roughness_cm == 0
    assert get_terrain("sand").friction > get_terrain("snow").friction


def test_unknown_terrain_lists_valid_ones():
    with pytest.raises(ValueError, match="valid terrains: flat, rock, moss"):
        get_terrain("lava")


def test_heightfield_replaces_the_floor_with_bumps_of_the_given_height():
    terrain = TerrainCfg("t", roughness_cm=4.0, size_m=4.0, seed=7)
    spec = mujoco.MjSpec.from_string(PLANE)
    apply_terrain(spec, terrain)
    m = spec.compile()
    assert m.geom_type[0] == mujoco.mjtGeom.mjGEOM_HFIELD
    h = terrain.heights()
    assert 0.035 < h.max() <= 0.04 and h.min() == 0.0
    # the compiled field spans the map: heights = normalised data × size[2]
    np.testing.assert_allclose(m.hfield_data.reshape(h.shape) * m.hfield_size[0, 2], h, atol=1e-6)
    # a ball dropped on a bump rests on it, above the plane
    d = mujoco.MjData(m)
    row, col = np.unravel_index(np.argmax(h), h.shape)
    xs = np.linspace(-2, 2, h.shape[0])
    d.qpos[:2] = xs[col], xs[row]
    for _ in range(600):
        mujoco.mj_step(m, d)
    assert d.qpos[2] > 0.05 + 0.02


def test_flat_terrain_leaves_the_plane():
    spec = mujoco.MjSpec.from_string(PLANE)
    apply_terrain(spec, TERRAINS["flat"])
    assert spec.compile().geom_type[0] == mujoco.mjtGeom.mjGEOM_PLANE


def test_terrain_friction_reaches_every_world_and_the_robot_stands_on_rock():
    env = VelocityEnv(EnvCfg(num_envs=8, terrain="rock", seed=1))
    assert np.all(env.friction == pytest.approx(1.0))
    env.command.hold({"vx": 0.0, "vy": 0.0, "yaw": 0.0})
    for _ in range(100):
        env.step(torch.zeros(8, 12))
    assert not env.terminated.any()
    env.set_terrain("moss")
    assert np.all(env.friction == pytest.approx(0.3)) and env.cfg.terrain == "moss"
