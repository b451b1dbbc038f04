"""The Go2-class quadruped (robot id ``quadruped``)."""

from .config import HERE, RobotCfg

_LEGS = ("FL", "FR", "RL", "RR")

QUADRUPED = RobotCfg(
    name="quadruped",
    mjcf=HERE / "quadruped.xml",
    joint_names=tuple(f"{leg}_{j}_joint" for leg in _LEGS for j in ("hip", "thigh", "calf")),
    default_pose=(0.0, 0.9, -1.8) * 4,
    undesired_contact_sensors=tuple(f"{leg}_thigh_touch" for leg in _LEGS),
    kp=(40.0,) * 12,
    kd=(1.0,) * 12,
    torque_limits=(23.7, 23.7, 45.43) * 4,
    base_height=0.27,
    swing_dirs=(0.0, 1.0, -2.0),
)
