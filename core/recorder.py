"""The session recorder: frames in, a rerun `.rrd` out (`session.rrd` in the run folder).

It logs each body's mesh once (static), then per frame the shown worlds' body transforms (rerun wants
xyzw quaternions; MuJoCo gives wxyz), qpos (so a replay is exact), commands, measured velocities, torques,
reward terms and latents, all buffered and sent with `send_columns` about once a second. Training metrics
go on the `iteration` timeline, frames on `sim_time`.
"""

from __future__ import annotations

import shutil
import threading
import warnings
from pathlib import Path

import mujoco
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from .frames import Frame, Kinematics, display_offsets

APP_ID = "leglab"
MIN_FREE_BYTES = 64 * 1024 * 1024
"""below this much free disk the recorder stops, with one warning, and the session goes on"""


def wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    return np.concatenate([q[..., 1:], q[..., :1]], axis=-1)


def body_meshes(model: mujoco.MjModel) -> dict[int, object]:
    """One trimesh per moving body with visible geoms (local body frame), via mjviser's conversion."""
    from mjviser.conversions import merge_geoms

    geoms: dict[int, list[int]] = {}
    for g in range(model.ngeom):
        b = int(model.geom_bodyid[g])
        if b > 0 and model.geom_rgba[g, 3] > 0:
            geoms.setdefault(b, []).append(g)
    return {b: merge_geoms(model, ids) for b, ids in geoms.items()}


def blueprint() -> rrb.Blueprint:
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(name="worlds", origin="/world"),
            rrb.Vertical(
                rrb.TimeSeriesView(name="reward terms", origin="/rewards"),
                rrb.TimeSeriesView(
                    name="commanded vs actual (world 0)", contents=["/command/w0", "/velocity/w0"]
                ),
                rrb.TimeSeriesView(name="torques (world 0)", origin="/torques/w0"),
                rrb.TimeSeriesView(name="latent neurons (world 0)", origin="/latent_neurons"),
                rrb.TimeSeriesView(name="training", origin="/train"),
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )


class Recorder:
    """A frame sink writing one `.rrd`; call `close()` at the end (a kill still leaves what was flushed)."""

    def __init__(
        self,
        path: Path,
        model: mujoco.MjModel,
        num_shown: int,
        config_text: str = "",
        flush_every: int = 100,
        robot: str = "quadruped",
    ):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.model = model
        self.names = [
            mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) or f"body{b}" for b in range(model.nbody)
        ]
        self.rec = rr.RecordingStream(APP_ID)
        self.rec.save(str(self.path), default_blueprint=blueprint())
        self.kin = Kinematics(model)  # body transforms relative to each world's grid cell
        self.flush_every = flush_every
        self.buf: list[Frame] = []
        self.lock = threading.Lock()
        self.enabled = True
        self.frames = 0
        self.rec.log(
            "/config",
            rr.TextDocument(config_text or "(no config)", media_type=rr.MediaType.MARKDOWN),
            static=True,
        )
        # what a replay needs to rebuild the scene
        self.rec.log("/leglab/robot", rr.TextDocument(robot), static=True)
        self.rec.log(
            "/world/ground",
            rr.Boxes3D(centers=[[0, 0, -0.005]], half_sizes=[[10, 10, 0.005]], colors=[[80, 90, 105]]),
            static=True,
        )
        meshes = body_meshes(model)
        offsets = display_offsets(num_shown)
        for k in range(num_shown):
            # each world drawn at its own grid cell, as in the browser lab; body transforms are relative to it
            self.rec.log(f"/world/w{k}", rr.Transform3D(translation=offsets[k]), static=True)
            for b, mesh in meshes.items():
                colors = getattr(mesh.visual, "vertex_colors", None)
                self.rec.log(
                    f"/world/w{k}/{self.names[b]}",
                    rr.Mesh3D(
                        vertex_positions=mesh.vertices,
                        triangle_indices=mesh.faces,
                        vertex_normals=mesh.vertex_normals,
                        vertex_colors=None if colors is None else colors[:, :3],
                    ),
                    static=True,
                )

    def __call__(self, frame: Frame) -> None:
        if not self.enabled:
            return
        with self.lock:
            self.buf.append(frame)
            if len(self.buf) >= self.flush_every:
                self._flush()

    def log_iteration(self, iteration: int, metrics: dict[str, float]) -> None:
        if not self.enabled:
            return
        with self.lock:
            self.rec.set_time("iteration", sequence=iteration)
            for k, v in metrics.items():
                if np.isfinite(v):
                    self.rec.log(f"/train/{k}", rr.Scalars(float(v)))
            self.rec.reset_time()

    def log_tsne(self, sim_time: float, points: np.ndarray, labels: list[str]) -> None:
        if not self.enabled:
            return
        with self.lock:
            self.rec.set_time("sim_time", duration=sim_time)
            classes = sorted(set(labels))
            palette = np.array([[230, 25, 75], [60, 180, 75], [67, 99, 216], [245, 130, 49], [145, 30, 180]])
            colors = palette[[classes.index(lab) % len(palette) for lab in labels]]
            self.rec.log("/tsne", rr.Points2D(points, labels=labels, colors=colors))
            self.rec.reset_time()

    def _flush(self) -> None:
        frames, self.buf = self.buf, []
        if not frames:
            return
        if shutil.disk_usage(self.path.parent).free < MIN_FREE_BYTES:
            self.enabled = False
            warnings.warn(
                f"recording to {self.path} stopped: the disk is nearly full; the session goes on",
                stacklevel=2,
            )
            return
        t = np.array([f.t for f in frames])
        idx = [rr.TimeColumn("sim_time", duration=t)]
        its = [f.iteration for f in frames]
        if all(i is not None for i in its):
            idx.append(rr.TimeColumn("iteration", sequence=np.array(its)))
        qpos = np.stack([f.qpos for f in frames])  # (T, K, nq)
        n_t, n_k = qpos.shape[:2]
        poses = self.kin(qpos.reshape(n_t * n_k, -1))
        xpos, xquat = poses.xpos, wxyz_to_xyzw(poses.xquat)
        xpos = xpos.reshape(n_t, n_k, -1, 3)
        xquat = xquat.reshape(n_t, n_k, -1, 4)
        send = self.rec.send_columns
        for k in range(n_k):
            for b in range(1, self.model.nbody):
                send(
                    f"/world/w{k}/{self.names[b]}",
                    indexes=idx,
                    columns=rr.Transform3D.columns(translation=xpos[:, k, b], quaternion=xquat[:, k, b]),
                )
            send(f"/state/qpos/w{k}", indexes=idx, columns=rr.Scalars.columns(scalars=qpos[:, k]))
            send(
                f"/command/w{k}",
                indexes=idx,
                columns=rr.Scalars.columns(scalars=np.stack([f.command[k] for f in frames])),
            )
            send(
                f"/velocity/w{k}",
                indexes=idx,
                columns=rr.Scalars.columns(scalars=np.stack([f.velocity[k] for f in frames])),
            )
            send(
                f"/torques/w{k}",
                indexes=idx,
                columns=rr.Scalars.columns(scalars=np.stack([f.torques[k] for f in frames])),
            )
            if all(f.latents is not None for f in frames):
                lat = np.stack([f.latents[k] for f in frames])
                send(f"/latents/w{k}", indexes=idx, columns=rr.Scalars.columns(scalars=lat))
                if k == 0:
                    for u in range(min(6, lat.shape[1])):
                        send(
                            f"/latent_neurons/unit_{u}",
                            indexes=idx,
                            columns=rr.Scalars.columns(scalars=lat[:, u]),
                        )
        for name in frames[0].rewards:
            vals = np.array([f.rewards.get(name, np.nan) for f in frames])
            send(f"/rewards/{name}", indexes=idx, columns=rr.Scalars.columns(scalars=vals))
        self.rec.flush()
        self.frames += len(frames)

    def close(self) -> None:
        with self.lock:
            if self.enabled:
                self._flush()
            self.enabled = False
            self.rec.flush()
            self.rec.disconnect()


def attach(env, num_shown: int, path: Path | None, config_text: str = ""):
    """Give `env` a frame stream (and, with a path, a recorder taking every step); return both."""
    from .frames import FrameStream

    stream = FrameStream(num_shown, env.num_envs)
    env.step_listeners.append(stream)
    recorder = None
    if path is not None:
        recorder = Recorder(path, env.sim.model, len(stream.worlds), config_text, robot=env.cfg.robot)
        stream.add_sink(recorder)
    return stream, recorder
