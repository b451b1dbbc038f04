"""Seed 003's overconstrained quadruped (robot id ``bennett``): each leg a Bennett linkage driven by a hip motor
and two coaxial motors, its loop closed by a MuJoCo `connect` constraint (robots/bennett.xml, written by
scripts/make_bennett.py). Unitree A1-class actuators: 33.5 N·m, kp 100, kd 10; the reptile start pose."""

import numpy as np

from .config import HERE, RobotCfg

_LEGS = ("FL", "FR", "RL", "RR")
_HIP = np.radians(45.0)

BENNETT = RobotCfg(
    name="bennett",
    mjcf=HERE / "bennett.xml",
    joint_names=tuple(f"{leg}_{j}_joint" for leg in _LEGS for j in ("hip", "coax1", "coax2")),
    default_pose=tuple(
        float(x)
        for leg in _LEGS
        for x in ((_HIP if leg[1] == "L" else -_HIP), np.radians(25.0), np.radians(20.0))
    ),
    kp=(100.0,) * 12,
    kd=(10.0,) * 12,
    torque_limits=(33.5,) * 12,
    base_height=0.24,
    # coaxial-1 against coaxial-2 shortens the loop's diagonal; the share both turn together keeps the foot
    # on the line to the hip (scripts/make_bennett.py's loop, differentiated at the stance)
    swing_dirs=(0.0, -1.0, 0.4625),
)
