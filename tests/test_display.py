"""The page's low-poly robot: the same kinematics as the sim's model, a fraction of the triangles."""

from types import SimpleNamespace

import mujoco
import numpy as np
from mjviser.conversions import merge_geoms

from leglab.app.lab.display import display_model

MJCF = """
<mujoco>
  <default><default class="leg"><geom type="capsule" size="0.02" fromto="0 0 0 0 0 -0.2"/></default></default>
  <worldbody>
    <geom name="floor" type="plane" size="5 5 0.1"/>
    <body name="trunk" pos="0 0 0.5">
      <freejoint/>
      <geom type="box" size="0.2 0.05 0.05"/>
      <site name="imu"/>
      <body name="left" pos="0.1 0.08 0">
        <joint name="l" axis="0 1 0"/>
        <geom type="cylinder" size="0.04 0.02" zaxis="0 1 0"/>
        <geom class="leg"/>
        <geom type="sphere" size="0.02" pos="0 0 -0.2"/>
      </body>
      <body name="right" pos="0.1 -0.08 0">
        <joint name="r" axis="0 1 0"/>
        <geom class="leg"/>
        <geom type="sphere" size="0.02" pos="0 0 -0.2"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def test_display_model_keeps_the_kinematics_with_few_triangles():
    sim = mujoco.MjSpec.from_string(MJCF).compile()
    shown = display_model(SimpleNamespace(spec=lambda: mujoco.MjSpec.from_string(MJCF)))

    assert mujoco.mjtGeom.mjGEOM_PLANE not in shown.geom_type  # the viewer draws its own ground
    assert shown.nbody == sim.nbody and shown.nq == sim.nq
    assert shown.nmesh == 3  # cylinder, capsule, sphere: the two legs share their meshes
    assert (shown.site_group == 5).all()  # hidden from mjviser, kept for the trails

    rng = np.random.default_rng(0)
    d_sim, d_shown = mujoco.MjData(sim), mujoco.MjData(shown)
    for _ in range(5):
        q = sim.qpos0.copy()
        q[7:] = rng.uniform(-1, 1, sim.nq - 7)
        d_sim.qpos[:] = d_shown.qpos[:] = q
        mujoco.mj_kinematics(sim, d_sim)
        mujoco.mj_kinematics(shown, d_shown)
        np.testing.assert_allclose(d_shown.xpos, d_sim.xpos, atol=1e-9)
        # every drawn geom sits where the sim's does (the plane, geom 0 of the sim, is gone)
        np.testing.assert_allclose(d_shown.geom_xpos, d_sim.geom_xpos[1:], atol=1e-6)

    def triangles(m):
        return sum(len(merge_geoms(m, [i]).faces) for i in range(m.ngeom) if m.geom_type[i] != 0)

    assert triangles(shown) * 4 < triangles(sim)
