import os

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")


@pytest.fixture
def tiny_mjcf() -> str:
    """A one-leg hopper-like fixture: a free trunk over a plane with one hinge and a foot sphere."""
    return """
<mujoco>
  <compiler angle="radian"/>
  <option timestep="0.005"/>
  <worldbody>
    <geom type="plane" size="2 2 0.1"/>
    <body name="trunk" pos="0 0 0.3">
      <freejoint/>
      <geom type="box" size="0.1 0.05 0.03" mass="2"/>
      <body name="leg" pos="0 0 -0.03">
        <joint name="knee" axis="0 1 0" range="-1 1"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.2" size="0.01" mass="0.2"/>
        <site name="foot" pos="0 0 -0.2" size="0.02"/>
      </body>
    </body>
  </worldbody>
  <actuator><position joint="knee" kp="10"/></actuator>
  <sensor><touch name="foot_touch" site="foot"/></sensor>
</mujoco>
"""
