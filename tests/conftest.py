import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import leglab  # noqa: F401  (sets MUJOCO_GL before any test loads mujoco)
from leglab.robots import RobotCfg, register_robot

sys.path.insert(0, str(Path(__file__).parent))  # the inline robot toys (robot_fixtures.py) import by name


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


@pytest.fixture
def sigkill_training():
    """Start `leglab train` in a subprocess, SIGKILL it once `model_25.pt` exists; return the run folder."""

    def run(run_dir: Path, iterations: int = 200) -> Path:
        cmd = [
            sys.executable,
            "-m",
            "leglab",
            "train",
            "--num-envs",
            "16",
            "--iterations",
            str(iterations),
            "--run-dir",
            str(run_dir),
        ]
        p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            deadline = time.time() + 240
            while not (run_dir / "model_25.pt").exists():
                assert time.time() < deadline and p.poll() is None, "no checkpoint appeared"
                time.sleep(0.2)
        finally:
            os.kill(p.pid, signal.SIGKILL)
            p.wait()
        return run_dir

    return run


TOY_BIPED = """
<mujoco model="toy_biped">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005"/>
  <default>
    <geom contype="0" conaffinity="1" rgba="0.6 0.6 0.65 1"/>
    <position kp="20" kv="0.5" forcerange="-8 8"/>
  </default>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 0.05" contype="1" conaffinity="0"/>
    <body name="trunk" pos="0 0 0.32">
      <freejoint/>
      <geom type="box" size="0.08 0.1 0.04" mass="3"/>
      <site name="imu"/>
      <site name="trunk_touch" type="box" size="0.09 0.11 0.05" rgba="0 0 0 0"/>
      <body name="L_thigh" pos="0 0.06 -0.04">
        <joint name="L_hip" axis="0 1 0" range="-1.5 1.5"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.13" size="0.015" mass="0.3"/>
        <body name="L_shin" pos="0 0 -0.13">
          <joint name="L_knee" axis="0 1 0" range="-2.4 0"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.13" size="0.012" mass="0.2"/>
          <geom name="L_foot" type="box" pos="0.02 0 -0.13" size="0.05 0.03 0.01" mass="0.05" priority="1"/>
          <site name="L_foot" pos="0 0 -0.13" size="0.025"/>
        </body>
      </body>
      <body name="R_thigh" pos="0 -0.06 -0.04">
        <joint name="R_hip" axis="0 1 0" range="-1.5 1.5"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.13" size="0.015" mass="0.3"/>
        <body name="R_shin" pos="0 0 -0.13">
          <joint name="R_knee" axis="0 1 0" range="-2.4 0"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.13" size="0.012" mass="0.2"/>
          <geom name="R_foot" type="box" pos="0.02 0 -0.13" size="0.05 0.03 0.01" mass="0.05" priority="1"/>
          <site name="R_foot" pos="0 0 -0.13" size="0.025"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position joint="L_hip"/><position joint="L_knee"/><position joint="R_hip"/><position joint="R_knee"/>
  </actuator>
  <sensor>
    <gyro name="gyro" site="imu"/>
    <velocimeter name="local_linvel" site="imu"/>
    <touch name="L_touch" site="L_foot"/>
    <touch name="R_touch" site="R_foot"/>
    <touch name="trunk_touch" site="trunk_touch"/>
  </sensor>
</mujoco>
"""


@pytest.fixture(scope="session")
def toy() -> RobotCfg:
    """The toy biped (4 joints, 2 feet) from the inline MJCF, registered for this process."""
    return register_robot(
        RobotCfg(
            name="toy_biped",
            mjcf=None,
            xml=TOY_BIPED,
            joint_names=("L_hip", "L_knee", "R_hip", "R_knee"),
            default_pose=(0.4, -0.8, 0.4, -0.8),
            legs=("L", "R"),
            foot_sensors=("L_touch", "R_touch"),
            foot_sites=("L_foot", "R_foot"),
            foot_geoms=("L_foot", "R_foot"),
            base_height=0.27,
            swing_dirs=(1.0, -2.0),
        )
    )


@pytest.fixture(scope="module")
def browser():
    """Debian's chromium, headless, driven by playwright (skipped where either is missing)."""
    from leglab.app.bench.browser import CHROMIUM, FLAGS, chromium_env

    sync_api = pytest.importorskip("playwright.sync_api")
    if not os.path.exists(CHROMIUM):
        pytest.skip("Debian chromium is not installed (apt install chromium)")
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=FLAGS, env=chromium_env())
        yield b
        b.close()


def pytest_collection_modifyitems(config, items):
    # the few longest tests first: on two workers (`-n 2`) the rest then fills in beside them, instead of one
    # worker waiting out a three-minute learning test at the end
    items.sort(key=lambda item: item.get_closest_marker("long") is None)
