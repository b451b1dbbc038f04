"""Editing a detected robot's model through MjSpec, and measuring the result (leglab.robots.detect)."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from .overrides import Overrides


def compile_spec(spec: mujoco.MjSpec, path: Path) -> mujoco.MjModel:
    try:
        return spec.compile()
    except Exception as e:
        raise ValueError(f"cannot compile {path}: {e}") from e


def geom_bottom(model, data, g: int) -> float:
    """The lowest world z [m] of geom `g`'s bounding box."""
    centre, half = model.geom_aabb[g, :3], model.geom_aabb[g, 3:]
    corners = centre + half * np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
    return float((data.geom_xpos[g] + corners @ data.geom_xmat[g].reshape(3, 3).T)[:, 2].min())


def absolute_asset_dirs(spec: mujoco.MjSpec, path: Path) -> None:
    """Meshes next to the file load wherever the rewritten model is compiled from (a recording, a run)."""
    base = path.resolve().parent
    spec.meshdir = str(base / spec.meshdir) if spec.meshdir else str(base)
    spec.texturedir = str(base / spec.texturedir) if spec.texturedir else str(base)


def float_the_root(spec: mujoco.MjSpec, notes: list[str]) -> None:
    root = spec.worldbody.first_body()
    if root is not None and not any(j.type == mujoco.mjtJoint.mjJNT_FREE for j in root.joints):
        root.add_freejoint(name="leglab_root")
        notes.append(f"URDF: a free joint added to the root link {root.name!r}")


TASK_TIMESTEP = 0.005
"""the built-in robots' physics step [s]: with the task's decimation of 4, a 20 ms (50 Hz) policy step"""


def retime(spec: mujoco.MjSpec, model: mujoco.MjModel, o: Overrides, notes: list[str]) -> None:
    """Every robot steps at the built-ins' 5 ms with implicitfast, unless the override file gives a timestep.

    A model's own step is chosen for its simulator, not for a policy: MuJoCo's 2 ms default (every URDF, many
    MJCFs) would make the env step 8 ms, so PPO's horizon, the gait's period in steps and the rewards' dt
    would all differ from the task's. Explicit Euler is unstable with PD damping on light links at this step;
    RK4 costs four evaluations per step."""
    dt = float(o.timestep or TASK_TIMESTEP)
    before = (float(model.opt.timestep), mujoco.mjtIntegrator(model.opt.integrator).name)
    spec.option.timestep, spec.option.integrator = dt, mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    if not np.isclose(before[0], dt) or before[1] != "mjINT_IMPLICITFAST":
        notes.append(
            f"physics: the model's {before[0] * 1000:g} ms {before[1].removeprefix('mjINT_')} step → "
            f"{dt * 1000:g} ms implicitfast"
            + ("" if o.timestep else ' (leglab\'s; "timestep" in the override file to change)')
        )


def compile_balanced(spec: mujoco.MjSpec, path: Path, notes: list[str]) -> mujoco.MjModel:
    """Compile the user's model. Description packages often ship link inertias that break the triangle
    inequality (A + B ≥ C), which MuJoCo refuses unless `balanceinertia` is on: then compile with it and write
    the balanced values back into the bodies, so the saved task model compiles as it is."""
    try:
        return spec.compile()
    except Exception as e:  # as compile_spec: mujoco's message, naming the file
        if "balanceinertia" not in str(e):
            raise ValueError(f"cannot compile {path}: {e}") from e
    spec.compiler.balanceinertia = True
    model = compile_spec(spec, path)
    changed = []
    for b in spec.bodies[1:]:
        i = model.body(b.name).id
        if not np.allclose(b.inertia, model.body_inertia[i]):
            changed.append(b.name)
        b.explicitinertial = True
        b.mass, b.ipos, b.iquat = float(model.body_mass[i]), model.body_ipos[i], model.body_iquat[i]
        b.inertia, b.fullinertia = model.body_inertia[i], [np.nan] * 6
    spec.compiler.balanceinertia = False
    notes.append(
        f"inertia: {len(changed)} link(s) broke A + B >= C and were balanced by MuJoCo's balanceinertia "
        f"({', '.join(changed[:4])}{', …' if len(changed) > 4 else ''})"
    )
    return model


def name_everything(spec: mujoco.MjSpec) -> None:
    for kind, items in (("body", spec.bodies), ("joint", spec.joints), ("geom", spec.geoms)):
        taken = {x.name for x in items if x.name}
        for i, x in enumerate(items):
            if not x.name:
                name = f"{kind}{i}"
                while name in taken:
                    name += "_"
                x.name = name
                taken.add(name)


def floor_name(spec: mujoco.MjSpec) -> str:
    for g in spec.worldbody.geoms:
        if g.type == mujoco.mjtGeom.mjGEOM_PLANE:
            return g.name
    return "floor"


def add_task_parts(
    spec, model, qpos, trunk, feet, foot_geoms, legs, joints, held, kp, kd, tau, held_kp, o
) -> None:
    name = lambda kind, i: mujoco.mj_id2name(model, kind, int(i))  # noqa: E731
    body = lambda b: spec.body(name(mujoco.mjtObj.mjOBJ_BODY, b))  # noqa: E731
    for a in list(spec.actuators):
        spec.delete(a)
    for s in list(spec.sensors):
        spec.delete(s)
    for k in list(spec.keys):
        spec.delete(k)
    for i, j in enumerate(joints):
        jn = name(mujoco.mjtObj.mjOBJ_JOINT, j)
        act = spec.add_actuator(name=f"{jn}_pd", target=jn, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=kp[i], kv=kd[i])
        act.forcelimited, act.forcerange = 1, [-tau[i], tau[i]]
        if model.jnt_limited[j]:
            act.ctrllimited, act.ctrlrange = 1, list(model.jnt_range[j])
    for j in held:  # a PD spring about the default pose, with no actuator
        sj = spec.joint(name(mujoco.mjtObj.mjOBJ_JOINT, j))
        sj.stiffness = [held_kp, 0.0, 0.0]
        sj.springref = float(qpos[model.jnt_qposadr[j]])
        sj.damping = [max(float(sj.damping[0]), held_kp / 30.0), 0.0, 0.0]
    tb = body(trunk)
    tb.add_site(name="leglab_imu")
    r = max(
        [
            float(model.geom_rbound[g] + np.linalg.norm(model.geom_pos[g]))
            for g in range(model.ngeom)
            if model.geom_bodyid[g] == trunk
        ]
        or [0.1]
    )
    tb.add_site(
        name="leglab_trunk_touch", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[1.2 * r, 0, 0], rgba=[0, 0, 0, 0]
    )
    spec.add_sensor(
        name="gyro", type=mujoco.mjtSensor.mjSENS_GYRO, objtype=mujoco.mjtObj.mjOBJ_SITE, objname="leglab_imu"
    )
    spec.add_sensor(
        name="local_linvel",
        type=mujoco.mjtSensor.mjSENS_VELOCIMETER,
        objtype=mujoco.mjtObj.mjOBJ_SITE,
        objname="leglab_imu",
    )
    spec.add_sensor(
        name="upvector",
        type=mujoco.mjtSensor.mjSENS_FRAMEZAXIS,
        objtype=mujoco.mjtObj.mjOBJ_SITE,
        objname="leglab_imu",
    )
    spec.add_sensor(
        name="leglab_trunk_touch",
        type=mujoco.mjtSensor.mjSENS_TOUCH,
        objtype=mujoco.mjtObj.mjOBJ_SITE,
        objname="leglab_trunk_touch",
    )
    for i, (f, g) in enumerate(zip(feet, foot_geoms, strict=True)):
        gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, g)
        body(f).add_site(
            name=f"leglab_foot_{i}",
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[1.5 * float(model.geom_rbound[gid]), 0, 0],
            pos=list(model.geom_pos[gid]),
            rgba=[0, 0, 0, 0],
        )
        spec.add_sensor(
            name=f"leglab_touch_{i}",
            type=mujoco.mjtSensor.mjSENS_TOUCH,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            objname=f"leglab_foot_{i}",
        )
    # bodies of one leg never need to touch each other (MuJoCo already skips parent and child)
    for f in feet:
        chain, b = [], f
        while b != trunk:
            chain.append(b)
            b = int(model.body_parentid[b])
        chain.append(trunk)
        for a in range(len(chain)):
            for c in range(a + 2, len(chain)):
                n1, n2 = name(mujoco.mjtObj.mjOBJ_BODY, chain[a]), name(mujoco.mjtObj.mjOBJ_BODY, chain[c])
                spec.add_exclude(bodyname1=n1, bodyname2=n2)
    if not any(g.type == mujoco.mjtGeom.mjGEOM_PLANE for g in spec.worldbody.geoms):
        spec.worldbody.add_geom(
            name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05], rgba=[0.3, 0.33, 0.38, 1]
        )
    if not spec.lights:
        spec.worldbody.add_light(pos=[0, 0, 3], dir=[0, 0, -1], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)


def slow_meshes(model, spec, o: Overrides, notes: list[str]) -> tuple[str, ...]:
    meshes = [
        mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g)
        for g in range(model.ngeom)
        if int(model.geom_type[g]) == int(mujoco.mjtGeom.mjGEOM_MESH)
        and (model.geom_contype[g] or model.geom_conaffinity[g])
    ]
    if not meshes:
        return ()
    if o.collision == "primitive":
        for (
            g
        ) in meshes:  # MuJoCo fits a primitive to a geom's mesh when the geom names one and a primitive type
            spec.geom(g).type = mujoco.mjtGeom.mjGEOM_CAPSULE
        notes.append(f"collision: {len(meshes)} collision meshes replaced by fitted capsules")
        return ()
    notes.append(
        f"warning: {len(meshes)} collision meshes ({', '.join(meshes[:4])}{', …' if len(meshes) > 4 else ''}) slow "
        'the batch: set "collision": "primitive" in the override file for fitted capsules'
    )
    return tuple(meshes)


# -- measuring the result ---------------------------------------------------------------------------
def settle(model, home: np.ndarray, pose: np.ndarray, seconds: float) -> tuple[float, bool]:
    """The trunk's height [m] after standing on the floor under PD, and whether it stayed upright."""
    d = mujoco.MjData(model)
    d.qpos[:] = home
    d.qpos[3:7] = (1, 0, 0, 0)
    mujoco.mj_kinematics(model, d)
    bottom = min(geom_bottom(model, d, g) for g in range(model.ngeom) if model.geom_bodyid[g] > 0)
    d.qpos[2] += 0.01 - bottom
    d.ctrl[:] = pose
    for _ in range(int(seconds / model.opt.timestep)):
        mujoco.mj_step(model, d)
    if not np.isfinite(d.qpos).all():
        return float(home[2]), False
    w, x, y, z = d.qpos[3:7]
    up_z = 1 - 2 * (x * x + y * y)
    return float(d.qpos[2]), bool(up_z > 0.8)


def lift_dirs(
    model, home: np.ndarray, feet: list[int], legs: list[list[int]], joints: list[int]
) -> list[float]:
    """Per leg, the joint motion that lifts the foot straight up by a tenth of the leg's length (damped least
    squares on the foot's Jacobian), from a pose nudged toward the middle of each joint's range: a straight
    leg is singular for a vertical lift. A leg of five joints or more also keeps its foot's orientation (a
    sole stays level), which leaves one lift instead of a redundant leg's arbitrary one."""
    d = mujoco.MjData(model)
    jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    out = []
    for i, leg in enumerate(legs):
        site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"leglab_foot_{i}")
        qa = np.array([model.jnt_qposadr[j] for j in leg])
        va = np.array([model.jnt_dofadr[j] for j in leg])
        limited = model.jnt_limited[leg].astype(bool)
        lo = np.where(limited, model.jnt_range[leg, 0], -np.inf)
        hi = np.where(limited, model.jnt_range[leg, 1], np.inf)
        mid = np.where(limited, model.jnt_range[leg].mean(axis=1), home[qa])

        def foot(q: np.ndarray, qa=qa, site=site) -> tuple[np.ndarray, np.ndarray]:
            d.qpos[:] = home
            d.qpos[3:7] = (1, 0, 0, 0)
            d.qpos[qa] = q
            mujoco.mj_kinematics(model, d)
            return d.site_xpos[site].copy(), d.site_xmat[site].reshape(3, 3).copy()

        q0 = home[qa].copy()
        q = start = np.clip(q0 + 0.1 * np.sign(mid - q0), lo, hi)
        p0, r0 = foot(start)
        target = p0 + (0.0, 0.0, 0.1 * max(float(home[2] - p0[2]), 0.05))
        turn = len(leg) >= 5
        for _ in range(60):
            p, r = foot(q)
            e = target - p
            if turn:  # the rotation from the foot's frame now back to its start, as an axis times angle
                e = np.concatenate([e, 0.5 * np.cross(r, r0, axisa=0, axisb=0).sum(0)])
            if np.linalg.norm(e) < 1e-5:
                break
            mujoco.mj_comPos(model, d)
            mujoco.mj_jacSite(model, d, jacp, jacr, site)
            jac = np.vstack([jacp, jacr])[:, va] if turn else jacp[:, va]
            step = jac.T @ np.linalg.solve(jac @ jac.T + 1e-4 * np.eye(len(e)), e)
            q = np.clip(q + step, lo, hi)
        dq = q - start
        if np.abs(dq).max() < 1e-6:
            out.extend([1.0] + [0.0] * (len(leg) - 1))
            continue
        # the first joint from the trunk that moves much (a thigh) carries the amplitude, as on the built-ins
        k = int(np.flatnonzero(np.abs(dq) >= 0.3 * np.abs(dq).max())[0])
        out.extend((dq / abs(dq[k])).tolist())
    return [round(x, 4) for x in out]
