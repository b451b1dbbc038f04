"""A small biped of Zerith1's class (robot id ``biped``; seed 002): 12 leg joints, Kp 20 and Kd 0.5."""

from .config import HERE, RobotCfg

_JOINTS = ("hip_yaw", "hip_roll", "hip_pitch", "knee", "ankle_pitch", "ankle_roll")

BIPED = RobotCfg(
    name="biped",
    mjcf=HERE / "biped.xml",
    joint_names=tuple(f"{leg}_{j}_joint" for leg in ("L", "R") for j in _JOINTS),
    default_pose=(0.0, 0.0, 0.3, 0.6, -0.3, 0.0) * 2,
    legs=("L", "R"),
    foot_sensors=("L_touch", "R_touch"),
    foot_sites=("L_foot", "R_foot"),
    foot_geoms=("L_foot", "R_foot"),
    undesired_contact_sensors=("L_shank_touch", "R_shank_touch"),
    kp=(20.0,) * 12,
    kd=(0.5,) * 12,
    torque_limits=(15.0, 20.0, 25.0, 30.0, 15.0, 10.0) * 2,
    base_height=0.6,
    # the hip swings the thigh forward, the knee folds twice as far, the ankle keeps the sole level
    swing_dirs=(0.0, 0.0, 1.0, 2.0, -1.0, 0.0),
)
