"""A detected robot's default pose and PD gains: what `detect` derives once the legs are known.

The pose is a home/stand keyframe, else the reference pose clipped into the joint ranges and moved off a
limit that a foot's lift runs into. The gains keep a position actuator's own; otherwise kp and kd come from
the torque limit, the static leg load and the joint's own inertia (see `gains`).
"""

from __future__ import annotations

import mujoco
import numpy as np

from .overrides import Overrides

HOME_NAMES = ("home", "stand", "default", "init", "standing", "ready")
"""keyframe names (case-insensitive, as prefixes) taken as the default pose"""
LIFT_ROOM = 0.35
"""the least room a lifting joint's default pose keeps before the limit its lift runs into [rad] (the
default swing amplitude, ActionCfg.amplitude)"""
MIN_PD_BANDWIDTH = 30.0
"""a derived PD gain's least natural frequency √(kp / I) [rad/s]; the Go1, A1 and Aliengo files get 36-92
from the static-load rule already, the Ant 2.5 (its joints then barely follow a 2 Hz gait)"""
MIN_PD_DAMPING = 0.5
"""a derived kd's least damping ratio kd / (2 √(kp I))"""


def movable(model, j: int) -> bool:
    return int(model.jnt_type[j]) in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))


def default_qpos(model) -> tuple[np.ndarray, str, bool]:
    """The default qpos, the note saying where it came from, and whether that was a keyframe."""
    for k in range(model.nkey):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_KEY, k) or ""
        if name.lower().startswith(HOME_NAMES):
            return model.key_qpos[k].copy(), f"default pose: keyframe {name!r}", True
    q = model.qpos0.copy()
    for j in range(model.njnt):
        if model.jnt_limited[j] and movable(model, j):
            a = model.jnt_qposadr[j]
            q[a] = np.clip(q[a], *model.jnt_range[j])
    return (
        q,
        "default pose: no home/stand/default keyframe; the reference pose, clipped into the joint ranges",
        False,
    )


def room_to_lift(
    model, joints: list[int], pose: np.ndarray, dirs: list[float]
) -> tuple[np.ndarray, list[int]]:
    """`pose` with each lifting joint moved at least LIFT_ROOM·|lift| from the limit its lift runs into (not
    past the range's middle), and which joints moved. A reference pose clipped into the ranges can sit on that
    limit (the MuJoCo Ant's ankles at 30°), and the swing's lift then only presses on it."""
    out, moved = pose.copy(), []
    for i, (j, lift) in enumerate(zip(joints, dirs, strict=True)):
        if not model.jnt_limited[j] or abs(lift) < 0.3:
            continue
        lo, hi = model.jnt_range[j]
        need = min(LIFT_ROOM * abs(lift), (hi - lo) / 2)
        if lift > 0 and hi - pose[i] < need - 1e-9:
            out[i] = hi - need
        elif lift < 0 and pose[i] - lo < need - 1e-9:
            out[i] = lo + need
        else:
            continue
        moved.append(i)
    return out, moved


def joint_inertia(model, qpos: np.ndarray, joints: list[int]) -> np.ndarray:
    """Each joint's own inertia at `qpos` [kg·m²]: its diagonal of the mass matrix, armature included."""
    d = mujoco.MjData(model)
    d.qpos[:] = qpos
    mujoco.mj_forward(model, d)
    full = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, d, full)
    return np.diag(full)[model.jnt_dofadr[joints]]


def gains(model, joints: list[int], static: float, inertia: np.ndarray, o: Overrides, notes: list[str]):
    """kp, kd and torque limit per joint (the overrides win), given the static leg load [N·m] and each
    joint's inertia; `notes` gets where they came from."""
    kp, kd, tau, why = [], [], [], set()
    raised = []
    for j, inert in zip(joints, inertia, strict=True):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j)
        acts = [
            a
            for a in range(model.nu)
            if model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT and model.actuator_trnid[a, 0] == j
        ]
        t, p, d = None, None, None
        if acts:
            a = acts[0]
            gear = abs(float(model.actuator_gear[a, 0]))
            if model.actuator_forcelimited[a]:
                t = float(np.max(np.abs(model.actuator_forcerange[a])))
            elif model.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_NONE and model.actuator_ctrllimited[a]:
                t = (
                    float(np.max(np.abs(model.actuator_ctrlrange[a])))
                    * gear
                    * float(model.actuator_gainprm[a, 0])
                )
            if (
                model.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_AFFINE
                and model.actuator_biasprm[a, 1] < 0
            ):
                p, d = float(model.actuator_gainprm[a, 0]) * gear, -float(model.actuator_biasprm[a, 2]) * gear
                why.add("position actuators: their own gains")
            else:
                why.add("motor actuators: replaced by PD position actuators")
        else:
            why.add("joints with no actuator: PD position actuators added")
        if t is None and model.jnt_actfrclimited[j]:
            t = float(np.max(np.abs(model.jnt_actfrcrange[j])))
        if t is None:
            t = 4.0 * static
            why.add(f"no torque limit in the model: 4 × the static leg load = {t:.1f} N·m")
        if p is None:
            # the static-load rule alone leaves a light robot with heavy rotors (the MuJoCo Ant's armature
            # is 1 kg·m² on a 0.9 kg body) a PD loop far slower than its gait: give each joint a bandwidth
            p = min(t / 0.5, max(static / 0.2, inert * MIN_PD_BANDWIDTH**2))
            d = max(p / 30.0, 2.0 * MIN_PD_DAMPING * np.sqrt(p * inert))
            if p > static / 0.2 or d > p / 30.0:
                raised.append(name)
        kp.append(float(o.kp.get(name, p)))
        kd.append(float(o.kd.get(name, d)))
        tau.append(float(o.torque_limits.get(name, t)))
    notes.extend(f"gains: {w}" for w in sorted(why))
    if raised:
        notes.append(
            f"gains: raised against the joints' own inertia (armature included), for a PD bandwidth of "
            f"{MIN_PD_BANDWIDTH:.0f} rad/s within the torque limit and damping ratio ≥ {MIN_PD_DAMPING}: "
            + ", ".join(raised)
        )
    return kp, kd, tau
