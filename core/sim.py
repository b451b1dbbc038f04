"""N MuJoCo worlds stepped together through `mujoco.batch.Batch` on all cores."""

from __future__ import annotations

import copy
from collections.abc import Callable

import mujoco
import mujoco.batch
import numpy as np

from ..robots import RobotCfg
from .terrain import TerrainCfg, TerrainGrid, apply_terrain

WARNINGS: list[str] = []
"""MuJoCo's instability warnings, kept instead of printed (the last 100)"""


def _keep_warning(msg: str) -> None:
    WARNINGS.append(msg)
    del WARNINGS[:-100]


mujoco.set_mju_user_warning(_keep_warning)


class BatchSim:
    """Batched physics with per-world reset and a guard against worlds that blow up.

    Arrays from `bind` are live views over the batch (float64). The step runs `decimation` physics
    substeps; sensors then describe the state one substep before the end, as mj_step leaves them.
    """

    def __init__(
        self,
        robot: RobotCfg,
        num_worlds: int,
        decimation: int = 4,
        nthread: int = 0,
        model: mujoco.MjModel | None = None,
    ):
        if num_worlds <= 0:
            raise ValueError(f"num_worlds must be positive, got {num_worlds}")
        self.robot = robot
        self.model = model if model is not None else robot.load_model()
        self.num_worlds = num_worlds
        self.decimation = decimation
        self.batch = mujoco.batch.Batch(self.model, num_worlds, nthread=nthread)
        self.qpos = self.batch.bind("qpos")
        self.qvel = self.batch.bind("qvel")
        self.ctrl = self.batch.bind("ctrl")
        self.sensordata = self.batch.bind("sensordata")
        self.actuator_force = self.batch.bind("actuator_force")
        self.xpos = self.batch.bind("xpos")
        self.xmat = self.batch.bind("xmat")
        key = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_KEY, "home")
        self.home_key = key
        self.qpos0 = self.model.key_qpos[key].copy() if key >= 0 else self.model.qpos0.copy()
        self.unstable_resets = 0
        """worlds reset because their state went non-finite or exploded, since construction"""
        self.batch.reset(keyframe=max(key, -1))
        self.time = self.batch.bind("time")

    @property
    def dt(self) -> float:
        """env step [s] = physics dt × decimation"""
        return float(self.model.opt.timestep) * self.decimation

    def sensor(self, name: str) -> np.ndarray:
        sid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SENSOR, name)
        if sid < 0:
            raise ValueError(f"no sensor {name!r} in model")
        adr, dim = self.model.sensor_adr[sid], self.model.sensor_dim[sid]
        return np.arange(adr, adr + dim)

    def step(self, substep_ctrl: Callable[[int], np.ndarray] | None = None) -> np.ndarray:
        """Advance every world by `decimation` substeps; return the ids of worlds found unstable.

        With `substep_ctrl`, substep s applies `substep_ctrl(s)` as every world's ctrl (action delays)."""
        expected = self.time + (self.decimation - 0.5) * self.model.opt.timestep
        # a state that is already broken (written from outside) never reaches the solver
        pre = ~np.isfinite(self.qpos).all(1) | ~np.isfinite(self.qvel).all(1) | ~np.isfinite(self.ctrl).all(1)
        if pre.any():
            self.qpos[pre], self.qvel[pre], self.ctrl[pre] = self.qpos0, 0.0, 0.0
        for s in range(1 if substep_ctrl is None else self.decimation):
            if substep_ctrl is not None:
                self.ctrl[:] = substep_ctrl(s)
            try:
                self.batch.step(nstep=self.decimation if substep_ctrl is None else 1)
            except mujoco.batch.SimulationError:
                pass  # the failing worlds are found below from their state
        # MuJoCo resets a diverging world to qpos0 itself, which shows as its clock falling behind
        bad = (self.time < expected) | ~np.isfinite(self.qpos).all(1) | ~np.isfinite(self.qvel).all(1)
        bad |= (np.abs(self.qvel) > 1e3).any(1) | pre
        ids = np.flatnonzero(bad)
        if ids.size:
            self.unstable_resets += ids.size
        return ids

    def set_state(self, ids: np.ndarray, qpos: np.ndarray, qvel: np.ndarray) -> None:
        """Write a new state into worlds `ids` and recompute their derived quantities."""
        if ids.size == 0:
            return
        self.batch.reset(ids=ids, keyframe=max(self.home_key, -1), stage=mujoco.mjtStage.mjSTAGE_NONE)
        self.qpos[ids] = qpos
        self.qvel[ids] = qvel
        self.batch.forward(ids=ids)


class LoopCloser:
    """Closes a model's kinematic loops (equality constraints, a Bennett leg's `connect`) in a written state by
    moving the joints no actuator drives, so a reset does not start with the loops pulled open: Gauss-Newton on
    the constraint residual over those joints' dofs."""

    def __init__(self, model: mujoco.MjModel, actuated_joints: np.ndarray):
        self.model = copy.copy(model)
        self.model.opt.jacobian = mujoco.mjtJacobian.mjJAC_DENSE  # efc_J read as a matrix
        self.data = mujoco.MjData(self.model)
        hinge = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
        actuated = set(actuated_joints.tolist())
        passive = [j for j in range(model.njnt) if int(model.jnt_type[j]) in hinge and j not in actuated]
        self.qadr = model.jnt_qposadr[passive]
        self.dofs = model.jnt_dofadr[passive]
        self.active = model.neq > 0 and len(passive) > 0

    def close(self, qpos: np.ndarray, qvel: np.ndarray | None = None, iterations: int = 8) -> np.ndarray:
        """`qpos` (k, nq) with each row's loops closed, and `qvel` (k, nv) moving along them (in place)."""
        if not self.active:
            return qpos
        m, d = self.model, self.data
        others = np.setdiff1d(np.arange(m.nv), self.dofs)
        for i, row in enumerate(qpos):
            d.qpos[:] = row
            for _ in range(iterations):
                mujoco.mj_fwdPosition(m, d)
                eq = d.efc_type[: d.nefc] == mujoco.mjtConstraint.mjCNSTR_EQUALITY
                if not eq.any():
                    break
                res = d.efc_pos[: d.nefc][eq]
                if np.abs(res).max() < 1e-6:
                    break
                jac = d.efc_J.reshape(d.nefc, m.nv)[eq][:, self.dofs]
                d.qpos[self.qadr] -= np.linalg.lstsq(jac, res, rcond=None)[0]
            row[:] = d.qpos
            if qvel is not None and eq.any():  # J_passive v_passive = −J_others v_others
                full = d.efc_J.reshape(d.nefc, m.nv)[eq]
                v = qvel[i]
                v[self.dofs] = np.linalg.lstsq(full[:, self.dofs], -full[:, others] @ v[others], rcond=None)[
                    0
                ]
        return qpos


def build_model(
    robot: RobotCfg, terrain: TerrainCfg | None = None, grid: TerrainGrid | None = None
) -> mujoco.MjModel:
    """The robot's model on `terrain` (default flat) or on a terrain `grid`, with its config's PD gains and
    torque limits."""
    spec = robot.spec()
    if grid is not None:
        grid.apply(spec, robot.floor_geom)
    elif terrain is not None:
        apply_terrain(spec, terrain, robot.floor_geom)
    return robot.load_model(spec)


def mujoco_id(model: mujoco.MjModel, kind: str, name: str) -> int:
    obj = {
        "geom": mujoco.mjtObj.mjOBJ_GEOM,
        "site": mujoco.mjtObj.mjOBJ_SITE,
        "body": mujoco.mjtObj.mjOBJ_BODY,
    }[kind]
    i = mujoco.mj_name2id(model, obj, name)
    if i < 0:
        raise ValueError(f"no {kind} {name!r} in model")
    return i
