"""Bring your own robot: read a legged MJCF or URDF and find what leglab needs, with no names to go by.

What is found, and how (`leglab robots inspect PATH` prints it, with the reasons):
- the floating base: the free joint (a URDF gets one on its root link; an MJCF without one is refused);
- the feet: the leaves of the body tree below the trunk whose lowest collision geometry lies near the
  robot's lowest point in its default pose (an arm's hand hangs higher and is not a foot);
- the legs: each foot's chain of hinge/slide joints up to the trunk, less the joints that several feet share
  (a waist): those, and every joint on no chain (arms, a head), are held at their default pose by PD springs;
- the leg order: front to back, then left to right in the trunk frame (FL, FR, RL, RR for a quadruped);
- the default pose: a keyframe named like home/stand/default, else the model's reference pose clipped into
  the joint ranges and moved 0.35 rad off a limit that a foot's lift runs into; its standing height from
  settling the robot on the ground under PD for 1.5 s;
- the gains: position actuators keep theirs; motor actuators and joints with no actuator get PD position
  actuators with kp = min(τ / 0.5 rad, max(the static leg load / 0.2 rad, I · 30² rad²/s²)) and
  kd = max(kp / 30, √(kp I)), where τ is the actuator's or the joint's own torque limit, else 4 × the static
  leg load (m g L / legs), and I the joint's own inertia, armature included (a bandwidth of 30 rad/s, damping
  ratio ≥ 0.5);
- the lift: per leg, the joint motion that raises the foot straight up (the pseudo-inverse of the foot's
  Jacobian), scaled so the first joint that moves much (a thigh) moves by ±1: the feedforward's swing shape on any leg.
Then, through MjSpec: the built-ins' 5 ms step with implicitfast (`build.retime`: the policy then runs at 50
Hz like theirs, whatever step the file chose), balanced inertias where MuJoCo refuses a URDF's, a ground
plane if there is none, an IMU site with gyro and velocimeter, a touch sensor
on each foot and on the trunk, a "home" keyframe, and contact exclusions within each leg.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from .build import (
    absolute_asset_dirs,
    add_task_parts,
    compile_balanced,
    compile_spec,
    float_the_root,
    floor_name,
    geom_bottom,
    lift_dirs,
    name_everything,
    retime,
    settle,
    slow_meshes,
)
from .config import RobotCfg
from .overrides import Overrides
from .pose_gains import LIFT_ROOM, default_qpos, gains, joint_inertia, movable, room_to_lift

_FOOT_BAND = 0.25
"""a leaf is a foot if its lowest point is within this fraction of the trunk's height of the lowest point"""
_SIDE = {2: ("L", "R"), 4: ("FL", "FR", "RL", "RR"), 6: ("FL", "FR", "ML", "MR", "RL", "RR")}


class NotLegged(ValueError):
    """The model is not a legged robot leglab can drive; the message says what is missing."""


@dataclass
class Detection:
    robot: RobotCfg
    notes: list[str] = field(default_factory=list)
    """why anything was chosen, or not: one line each"""
    overrides: dict = field(default_factory=dict)
    """what was detected, in the override file's form (edit and pass back with --robot-cfg)"""
    mass: float = 0.0
    held: tuple[str, ...] = ()
    slow_meshes: tuple[str, ...] = ()

    def report(self) -> str:
        r = self.robot
        legs = [
            f"  {leg}: foot body {self.overrides['feet'][i]!r}, joints "
            + ", ".join(j for j, k in zip(r.joint_names, r.leg_of_joint, strict=True) if k == i)
            for i, leg in enumerate(r.legs)
        ]
        lines = [
            f"robot {r.name!r}: {r.num_feet} legs, {r.num_joints} leg joints, {self.mass:.2f} kg",
            f"trunk: {self.overrides['trunk']!r} (the free joint's body); standing height {r.base_height:.3f} m",
            "legs (policy order):",
            *legs,
            "default pose [rad]: " + ", ".join(f"{q:+.3f}" for q in r.default_pose),
            "kp [N·m/rad]: " + ", ".join(f"{k:.1f}" for k in r.kp),
            "kd [N·m·s/rad]: " + ", ".join(f"{k:.2f}" for k in r.kd),
            "torque limits [N·m]: " + ", ".join(f"{t:.1f}" for t in r.torque_limits),
            "lift per joint: " + ", ".join(f"{d:+.2f}" for d in r.joint_dirs),
            "held by PD (not in the action): " + (", ".join(self.held) or "none"),
            *self.notes,
        ]
        return "\n".join(lines)


def detect(path: str | Path, overrides: Overrides | None = None, settle_s: float = 1.5) -> Detection:
    """The robot in MJCF/URDF file `path`, with what `overrides` (an edited inspect file) fixes."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no robot file {path}")
    o = overrides or Overrides()
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except Exception as e:
        raise ValueError(f"cannot load {path}: {e}") from e
    notes: list[str] = []
    absolute_asset_dirs(spec, path)
    is_urdf = path.suffix.lower() == ".urdf"
    if is_urdf:
        float_the_root(spec, notes)
    name_everything(spec)
    model = compile_balanced(spec, path, notes)
    free = np.flatnonzero(model.jnt_type == int(mujoco.mjtJoint.mjJNT_FREE))
    if free.size == 0:
        raise NotLegged(f"{path}: not a legged robot: no free joint (a floating base) in the model")
    if free[0] != 0:
        raise NotLegged(f"{path}: the robot's free joint must be the model's first joint")
    trunk = int(model.jnt_bodyid[0]) if o.trunk is None else _id(model, "body", o.trunk, path)
    tree = _Tree(model, trunk)
    if not tree.movable:
        raise NotLegged(
            f"{path}: not a legged robot: no hinge or slide joint below the trunk could move a leg"
        )

    qpos, home_note, from_key = default_qpos(model)
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    data.qpos[3:7] = (1, 0, 0, 0)
    mujoco.mj_kinematics(model, data)

    feet = _find_feet(model, data, tree, o, path, notes)
    legs, held = _split_legs(model, tree, feet, o, notes)
    order = _leg_order(data, trunk, feet)
    feet, legs = [feet[i] for i in order], [legs[i] for i in order]
    leg_names = tuple(o.legs) if o.legs else _SIDE.get(len(feet), tuple(f"leg{i}" for i in range(len(feet))))
    if len(leg_names) != len(feet):
        raise ValueError(f"{path}: the override names {len(leg_names)} legs for {len(feet)} feet")
    controlled, held = _controlled(model, held, o, path)
    joints = [j for leg in legs for j in leg] + controlled
    jname = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in joints]
    bname = lambda b: mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b)  # noqa: E731

    mass = float(model.body_subtreemass[trunk])
    reach = float(np.mean([np.linalg.norm(data.xpos[f] - data.xpos[trunk]) for f in feet]))
    static = mass * 9.81 * reach / len(feet)
    pose = np.array(
        [o.default_pose.get(n, qpos[model.jnt_qposadr[j]]) for n, j in zip(jname, joints, strict=True)]
    )
    kp, kd, tau = gains(model, joints, static, joint_inertia(model, qpos, joints), o, notes)
    held_names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in held]
    held_kp = float(np.median(kp)) if len(kp) else 1.0

    foot_geoms = [_lowest_geom(model, data, f) for f in feet]
    add_task_parts(spec, model, qpos, trunk, feet, foot_geoms, legs, joints, held, kp, kd, tau, held_kp, o)
    retime(spec, model, o, notes)
    slow = slow_meshes(model, spec, o, notes)
    # the task's model: actuators in leg order, sensors, ground, keyframe
    qadr = model.jnt_qposadr[joints]
    home = qpos.copy()
    home[qadr] = pose
    key = spec.add_key(name="home", qpos=home.tolist(), ctrl=pose.tolist())
    task = compile_spec(spec, path)

    def lifts() -> list[float]:  # the controlled extra joints do not lift a foot
        return lift_dirs(task, home, feet, legs, joints) + [0.0] * len(controlled)

    dirs = lifts()
    if not o.default_pose and not from_key:
        roomy, moved = room_to_lift(model, joints, pose, dirs)
        if moved:
            pose = roomy
            home[qadr] = pose
            key.qpos, key.ctrl = home.tolist(), pose.tolist()
            task = compile_spec(spec, path)
            dirs = lifts()
            notes.append(
                f"default pose: moved off a joint limit that left the foot no room to lift ({LIFT_ROOM} rad "
                "along the lift): " + ", ".join(jname[i] for i in moved)
            )
    height, upright = settle(task, home, pose, settle_s)
    chosen = home_note
    if not upright and not o.default_pose and not from_key:
        # a description package's reference pose is often straight-legged: crouch each leg along its lift
        lo = np.where(model.jnt_limited[joints], model.jnt_range[joints, 0], -np.inf)
        hi = np.where(model.jnt_limited[joints], model.jnt_range[joints, 1], np.inf)
        for crouch in (0.3, 0.6):
            trial = np.clip(pose + crouch * np.asarray(dirs), lo, hi)
            home_t = home.copy()
            home_t[qadr] = trial
            h, up = settle(task, home_t, trial, settle_s)
            if up:
                pose, home, height, upright = trial, home_t, h, True
                chosen = (
                    f"default pose: no home/stand/default keyframe; the reference pose (clipped into the joint "
                    f"ranges) fell, so each leg crouched by {crouch} rad along its lift, which stood"
                )
                key.qpos, key.ctrl = home.tolist(), pose.tolist()
                task = compile_spec(spec, path)
                dirs = lifts()
                break
    notes.insert(0, chosen)
    if not upright:
        notes.append(
            "warning: the robot did not stay upright settling in its default pose; give default_pose in the "
            "override file"
        )
    leg_of = tuple(i for i, leg in enumerate(legs) for _ in leg) + tuple(
        _nearest_leg(data, model, j, legs) for j in controlled
    )
    name = o.name or path.stem
    robot = RobotCfg(
        name=name,
        mjcf=None,
        joint_names=tuple(jname),
        default_pose=tuple(float(q) for q in pose),
        legs=leg_names,
        foot_sensors=tuple(f"leglab_touch_{i}" for i in range(len(feet))),
        foot_sites=tuple(f"leglab_foot_{i}" for i in range(len(feet))),
        foot_geoms=tuple(foot_geoms),
        trunk_sensor="leglab_trunk_touch",
        kp=tuple(kp),
        kd=tuple(kd),
        torque_limits=tuple(tau),
        base_height=float(o.base_height or height),
        floor_geom=floor_name(spec),
        xml=spec.to_xml(),
        joint_legs=leg_of,
        lift_dirs=tuple(o.lift.get(n, d) for n, d in zip(jname, dirs, strict=True)),
        source=str(path.resolve()),
    )
    det = Detection(robot, notes, mass=mass, held=tuple(held_names), slow_meshes=slow)
    det.overrides = {
        "name": name,
        "trunk": bname(trunk),
        "feet": [bname(f) for f in feet],
        "legs": list(leg_names),
        "default_pose": dict(zip(jname, map(float, pose), strict=True)),
        "kp": dict(zip(jname, kp, strict=True)),
        "kd": dict(zip(jname, kd, strict=True)),
        "torque_limits": dict(zip(jname, tau, strict=True)),
        "lift": dict(zip(jname, robot.lift_dirs, strict=True)),
        "base_height": robot.base_height,
        "control": list(o.control),
        "timestep": o.timestep,
        "collision": o.collision,
    }
    return det


# -- reading the model ------------------------------------------------------------------------------
class _Tree:
    """The bodies below the trunk and the movable joints on the way to each."""

    def __init__(self, model: mujoco.MjModel, trunk: int):
        self.children: dict[int, list[int]] = {b: [] for b in range(model.nbody)}
        for b in range(1, model.nbody):
            self.children[int(model.body_parentid[b])].append(b)
        self.below, stack = [], [trunk]
        while stack:
            b = stack.pop()
            self.below.append(b)
            stack.extend(self.children[b])
        self.below.remove(trunk)
        self.path_ok = set(self.below)
        self.movable = [
            j for j in range(model.njnt) if movable(model, j) and model.jnt_bodyid[j] in self.path_ok
        ]
        self.path: dict[int, list[int]] = {}
        """body → movable joints from the trunk down to it"""
        for b in self.below:
            chain, x = [], b
            while x != trunk:
                chain = [j for j in self.movable if model.jnt_bodyid[j] == x] + chain
                x = int(model.body_parentid[x])
            self.path[b] = chain
        self.leaves = [b for b in self.below if not self.children[b]]


def _find_feet(model, data, tree: _Tree, o: Overrides, path: Path, notes: list[str]) -> list[int]:
    if o.feet:
        feet = [_id(model, "body", f, path) for f in o.feet]
        notes.append("feet: from the override file")
    else:
        # a chain's end is its leaf, or the nearest body above it with collision geometry (a leaf that only
        # carries a site or a frame)
        ends = {_with_geoms(model, b, int(model.jnt_bodyid[0])) for b in tree.leaves}
        low = {b: _lowest_point(model, data, b) for b in ends if b is not None and tree.path[b]}
        low = {b: z for b, z in low.items() if z is not None}
        if not low:
            raise NotLegged(
                f"{path}: not a legged robot: no jointed chain below the trunk ends in a collision geom"
            )
        zmin = min(low.values())
        trunk_z = float(data.xpos[int(model.jnt_bodyid[0])][2])
        band = max(_FOOT_BAND * (trunk_z - zmin), 0.01)
        feet = [b for b, z in low.items() if z - zmin <= band]
        higher = [b for b in low if b not in feet]
        # toes of one leg share all its joints: keep the lowest
        by_chain: dict[tuple, int] = {}
        for f in feet:
            key = tuple(tree.path[f])
            if key not in by_chain or low[f] < low[by_chain[key]]:
                by_chain[key] = f
        feet = list(by_chain.values())
        if higher:
            names = ", ".join(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) for b in higher)
            notes.append(f"not feet (their chains end {band:.2f} m or more above the lowest point): {names}")
    if len(feet) < 2:
        raise NotLegged(f"{path}: not a legged robot: {len(feet)} foot found, two or more are needed")
    return feet


def _with_geoms(model, body: int, trunk: int) -> int | None:
    while body != trunk:
        if _collision_geoms(model, body):
            return body
        body = int(model.body_parentid[body])
    return None


def _split_legs(model, tree: _Tree, feet: list[int], o: Overrides, notes: list[str]):
    """Each foot's own joints (trunk to foot), and the movable joints no leg owns (held at their pose)."""
    count: dict[int, int] = {}
    for f in feet:
        for j in tree.path[f]:
            count[j] = count.get(j, 0) + 1
    legs = [[j for j in tree.path[f] if count[j] == 1] for f in feet]
    for f, leg in zip(feet, legs, strict=True):
        if not leg:
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, f)
            raise NotLegged(f"not a legged robot: the foot {name!r} has no joint of its own to move it")
    owned = {j for leg in legs for j in leg}
    held = [j for j in tree.movable if j not in owned]
    shared = [j for j in held if count.get(j, 0) > 1]
    if shared:
        names = ", ".join(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in shared)
        notes.append(f"joints on several legs' chains (a waist), held: {names}")
    return legs, held


def _controlled(model, held: list[int], o: Overrides, path: Path) -> tuple[list[int], list[int]]:
    """The held joints the override file asks to control (they join the action after the legs' joints)."""
    name = lambda j: mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j)  # noqa: E731
    by_name = {name(j): j for j in held}
    unknown = [n for n in o.control if n not in by_name]
    if unknown:
        raise ValueError(
            f"{path}: control names {', '.join(unknown)}, which are not held joints; held: "
            + (", ".join(by_name) or "none")
        )
    controlled = [by_name[n] for n in o.control]
    return controlled, [j for j in held if j not in controlled]


def _nearest_leg(data, model, j: int, legs: list[list[int]]) -> int:
    """The leg a controlled joint is grouped with (its torques are plotted there): the one whose first joint
    is nearest."""
    at = data.xanchor[j]
    return int(np.argmin([np.linalg.norm(data.xanchor[leg[0]] - at) for leg in legs]))


def _leg_order(data, trunk: int, feet: list[int]) -> list[int]:
    """Front pairs first, left before right, in the trunk frame (x forward, y left)."""
    rel = (data.xpos[feet] - data.xpos[trunk]) @ data.xmat[trunk].reshape(3, 3)
    by_x = sorted(range(len(feet)), key=lambda i: -rel[i, 0])
    if len(feet) % 2:
        return by_x
    out = []
    for k in range(0, len(feet), 2):
        out.extend(sorted(by_x[k : k + 2], key=lambda i: -rel[i, 1]))
    return out


def _lowest_point(model, data, body: int) -> float | None:
    zs = [geom_bottom(model, data, g) for g in _collision_geoms(model, body)]
    return min(zs) if zs else None


def _lowest_geom(model, data, body: int) -> str:
    geoms = _collision_geoms(model, body)
    g = min(geoms, key=lambda g: geom_bottom(model, data, g))
    return mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g)


def _collision_geoms(model, body: int) -> list[int]:
    return [
        g
        for g in range(model.ngeom)
        if model.geom_bodyid[g] == body and (model.geom_contype[g] or model.geom_conaffinity[g])
    ]


def _id(model, kind: str, name: str, path: Path) -> int:
    obj = {"body": mujoco.mjtObj.mjOBJ_BODY, "joint": mujoco.mjtObj.mjOBJ_JOINT}[kind]
    i = mujoco.mj_name2id(model, obj, name)
    if i < 0:
        raise ValueError(f"{path}: the override names {kind} {name!r}, which the model does not have")
    return i


def write_overrides(det: Detection, path: Path) -> Path:
    path.write_text(json.dumps(det.overrides, indent=2) + "\n")
    return path
