"""Typed robot descriptions: what the simulator and tasks need to know beyond the MJCF."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import mujoco

from ..core.terrain import TerrainCfg, apply_terrain

HERE = Path(__file__).parent


@dataclass(frozen=True)
class RobotCfg:
    name: str
    """robot id used on the command line"""
    mjcf: Path
    """MJCF file; its actuators must follow `joint_names` order"""
    joint_names: tuple[str, ...]
    """actuated joints, in action order"""
    default_pose: tuple[float, ...]
    """nominal joint angles q0 [rad], in `joint_names` order"""
    legs: tuple[str, ...] = ("FL", "FR", "RL", "RR")
    """leg prefixes, in gait phase-table order"""
    foot_sensors: tuple[str, ...] = ("FL_touch", "FR_touch", "RL_touch", "RR_touch")
    """touch sensors on the feet, in `legs` order"""
    foot_sites: tuple[str, ...] = ("FL_foot", "FR_foot", "RL_foot", "RR_foot")
    """sites at the foot centres, in `legs` order"""
    foot_geoms: tuple[str, ...] = ("FL_foot", "FR_foot", "RL_foot", "RR_foot")
    """the feet's collision geoms (their friction is randomised), in `legs` order"""
    trunk_sensor: str = "trunk_touch"
    """touch sensor around the trunk: contact there ends the episode"""
    undesired_contact_sensors: tuple[str, ...] = ()
    """touch sensors on links that should not touch the ground (thighs)"""
    kp: tuple[float, ...] = ()
    """PD stiffness per joint [N·m/rad]"""
    kd: tuple[float, ...] = ()
    """PD damping per joint [N·m·s/rad]"""
    torque_limits: tuple[float, ...] = ()
    """actuator torque limit per joint [N·m]"""
    base_height: float = 0.27
    """nominal trunk height when standing [m]"""
    swing_dirs: tuple[float, float] = (1.0, -2.0)
    """feedforward lift direction for (thigh, calf) per unit amplitude; calf flexes twice the thigh"""
    floor_geom: str = "floor"
    """the ground geom a terrain replaces with its heightfield"""
    extra: dict = field(default_factory=dict)

    @property
    def num_joints(self) -> int:
        return len(self.joint_names)

    def load_model(self, terrain: TerrainCfg | None = None) -> mujoco.MjModel:
        """Compile the MJCF on `terrain` (default flat) and write this config's PD gains and torque limits into it."""
        try:
            spec = mujoco.MjSpec.from_file(str(self.mjcf))
            if terrain is not None:
                apply_terrain(spec, terrain, self.floor_geom)
            model = spec.compile()
        except Exception as e:  # mujoco raises ValueError with the parser's message
            raise ValueError(f"cannot load MJCF {self.mjcf}: {e}") from e
        return self.apply_gains(model)

    def apply_gains(self, model: mujoco.MjModel) -> mujoco.MjModel:
        if model.nu != self.num_joints:
            raise ValueError(
                f"{self.name}: MJCF has {model.nu} actuators, config lists {self.num_joints} joints"
            )
        for i, jname in enumerate(self.joint_names):
            jid = model.actuator_trnid[i, 0]
            actual = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, jid)
            if actual != jname:
                raise ValueError(f"{self.name}: actuator {i} drives {actual!r}, config expects {jname!r}")
            if self.kp:
                # position actuator: force = kp*(ctrl - q) - kd*qdot
                model.actuator_gainprm[i, 0] = self.kp[i]
                model.actuator_biasprm[i, 1] = -self.kp[i]
                model.actuator_biasprm[i, 2] = -self.kd[i]
            if self.torque_limits:
                model.actuator_forcelimited[i] = 1
                model.actuator_forcerange[i] = (-self.torque_limits[i], self.torque_limits[i])
        return model
