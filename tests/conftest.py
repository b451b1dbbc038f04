import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import leglab  # noqa: F401  (sets MUJOCO_GL before any test loads mujoco)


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
