"""Typed robot descriptions: what the simulator and tasks need to know beyond the MJCF. Data only."""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from functools import cached_property
from pathlib import Path

import mujoco
import numpy as np

HERE = Path(__file__).parent


@dataclass(frozen=True)
class RobotCfg:
    name: str
    """robot id used on the command line"""
    mjcf: Path | None
    """MJCF file; its actuators must follow `joint_names` order (None: the model is `xml`)"""
    joint_names: tuple[str, ...]
    """actuated joints, in action order; each starts with its leg's name"""
    default_pose: tuple[float, ...]
    """nominal joint angles q0 [rad], in `joint_names` order"""
    legs: tuple[str, ...] = ("FL", "FR", "RL", "RR")
    """leg names (joint-name prefixes), in gait phase-table order"""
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
    swing_dirs: tuple[float, ...] = (0.0, 1.0, -2.0)
    """feedforward lift per unit amplitude of each joint of a leg, in the leg's joint order (hip, thigh,
    calf): the first joint with direction ±1 is the swing joint the amplitude is measured on"""
    floor_geom: str = "floor"
    """the ground geom a terrain replaces with its heightfield"""
    xml: str = ""
    """the MJCF itself, when there is no file (a recorded, a detected or an inline robot)"""
    joint_legs: tuple[int, ...] = ()
    """the leg index of each joint; empty: from the joint names' leg prefixes"""
    lift_dirs: tuple[float, ...] = ()
    """each joint's feedforward lift per unit amplitude; empty: from `swing_dirs` by position in the leg"""
    source: str = ""
    """the user's MJCF/URDF file this robot was detected from (leglab.robots.detect), if any"""

    def __post_init__(self) -> None:
        if len(self.default_pose) != self.num_joints:
            raise ValueError(
                f"{self.name}: default_pose has {len(self.default_pose)} angles for {self.num_joints} joints"
            )
        for sensors in ("foot_sensors", "foot_sites", "foot_geoms"):
            if len(getattr(self, sensors)) != self.num_feet:
                raise ValueError(f"{self.name}: {sensors} must name one per leg ({', '.join(self.legs)})")
        _ = self.leg_of_joint  # every joint must belong to a leg: raises otherwise
        if self.lift_dirs:
            if len(self.lift_dirs) != self.num_joints:
                raise ValueError(
                    f"{self.name}: lift_dirs has {len(self.lift_dirs)} values for {self.num_joints} joints"
                )
            _ = self.swing_joints
        elif 1.0 not in np.abs(self.swing_dirs):
            raise ValueError(f"{self.name}: swing_dirs needs one joint with direction ±1 (the swing joint)")

    @property
    def num_joints(self) -> int:
        return len(self.joint_names)

    @property
    def num_feet(self) -> int:
        return len(self.legs)

    @cached_property
    def leg_of_joint(self) -> tuple[int, ...]:
        """The leg index of each joint: `joint_legs`, else from the joint names' prefixes."""
        if self.joint_legs:
            if len(self.joint_legs) != self.num_joints or not all(
                0 <= k < self.num_feet for k in self.joint_legs
            ):
                raise ValueError(
                    f"{self.name}: joint_legs must give a leg in 0..{self.num_feet - 1} per joint"
                )
            return tuple(int(k) for k in self.joint_legs)
        out = []
        for j in self.joint_names:
            legs = [i for i, leg in enumerate(self.legs) if j.startswith(leg)]
            if not legs:
                raise ValueError(f"{self.name}: joint {j!r} starts with no leg name ({', '.join(self.legs)})")
            out.append(max(legs, key=lambda i: len(self.legs[i])))
        return tuple(out)

    @cached_property
    def joint_dirs(self) -> tuple[float, ...]:
        """Each joint's feedforward lift per unit amplitude (`lift_dirs`, else its leg's `swing_dirs` by position
        in the leg)."""
        if self.lift_dirs:
            return tuple(float(x) for x in self.lift_dirs)
        seen: dict[int, int] = {}
        out = []
        for leg in self.leg_of_joint:
            i = seen.get(leg, 0)
            seen[leg] = i + 1
            out.append(self.swing_dirs[i] if i < len(self.swing_dirs) else 0.0)
        return tuple(out)

    @cached_property
    def swing_joints(self) -> tuple[int, ...]:
        """Per leg, the joint whose flexion is the amplitude (the thigh of a three-joint leg): its first joint
        with lift direction ±1."""
        dirs, legs = np.abs(self.joint_dirs), self.leg_of_joint
        out = []
        for k in range(self.num_feet):
            own = [j for j in range(self.num_joints) if legs[j] == k and abs(dirs[j] - 1.0) < 1e-6]
            if not own:
                raise ValueError(
                    f"{self.name}: leg {self.legs[k]!r} needs a joint with lift direction ±1 (the swing joint)"
                )
            out.append(own[0])
        return tuple(out)

    def joint_short_names(self) -> list[str]:
        """Joint names without their leg prefix ("FL_thigh_joint" → "thigh"), for plot legends."""
        out = []
        for j, leg in zip(self.joint_names, self.leg_of_joint, strict=True):
            if not j.startswith(self.legs[leg]):
                out.append(j.removesuffix("_joint"))
                continue
            short = j[len(self.legs[leg]) :].strip("_")
            out.append(short.removesuffix("_joint") or j)
        return out

    def spec(self) -> mujoco.MjSpec:
        """The model as an editable spec; a malformed MJCF is a ValueError naming the file."""
        try:
            if self.xml:
                return mujoco.MjSpec.from_string(self.xml)
            return mujoco.MjSpec.from_file(str(self.mjcf))
        except Exception as e:  # mujoco raises ValueError with the parser's message
            raise ValueError(f"cannot load MJCF {self.mjcf or self.name}: {e}") from e

    def mjcf_text(self) -> str:
        return self.xml or Path(self.mjcf).read_text()

    def load_model(self, spec: mujoco.MjSpec | None = None) -> mujoco.MjModel:
        """Compile the MJCF (or an edited `spec` of it) and write this config's PD gains and torque limits."""
        try:
            model = (spec or self.spec()).compile()
        except Exception as e:
            raise ValueError(f"cannot load MJCF {self.mjcf or self.name}: {e}") from e
        return self.apply_gains(model)

    def apply_gains(self, model: mujoco.MjModel) -> mujoco.MjModel:
        if model.nu != self.num_joints:
            raise ValueError(
                f"{self.name}: MJCF has {model.nu} actuators, config lists {self.num_joints} joints"
            )
        if model.njnt == 0 or model.jnt_type[0] != mujoco.mjtJoint.mjJNT_FREE:
            raise ValueError(f"{self.name}: the model's first joint must be the trunk's free joint")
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

    def joint_ids(self, model: mujoco.MjModel) -> np.ndarray:
        """The actuated joints' ids in `model`, in action order; a missing joint is an error."""
        ids = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in self.joint_names])
        if ids.min() < 0:
            raise ValueError(f"{self.name}: the model lacks joint {self.joint_names[int(ids.argmin())]!r}")
        return ids

    def joint_addresses(self, model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
        """qpos and qvel addresses of the actuated joints, in action order (other joints may sit between)."""
        ids = self.joint_ids(model)
        return model.jnt_qposadr[ids].astype(np.int64), model.jnt_dofadr[ids].astype(np.int64)

    def to_dict(self) -> dict:
        """JSON-ready, with the MJCF text inlined: a recording replays the robot without its file."""
        d = asdict(self)
        d["mjcf"], d["xml"] = None, self.mjcf_text()
        return d

    @staticmethod
    def from_dict(d: dict) -> RobotCfg:
        names = {f.name for f in fields(RobotCfg)}
        d = {k: tuple(v) if isinstance(v, list) else v for k, v in d.items() if k in names}
        return RobotCfg(**d)
