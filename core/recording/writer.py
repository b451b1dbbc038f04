"""Writing a session: frames in, a rerun `.rrd` out (per-frame series buffered, sent with `send_columns`)."""

from __future__ import annotations

import json
import shutil
import threading
import warnings
from pathlib import Path

import mujoco
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from ...robots import RobotCfg
from ..commands import COMMAND_LABELS
from ..frames import Embedding, Frame, Kinematics, display_offsets
from .format import APP_ID, FORMAT_VERSION, Paths, wxyz_to_xyzw

MIN_FREE_BYTES = 64 * 1024 * 1024
"""below this much free disk the recorder stops, with one warning, and the session goes on"""
PALETTE = np.array([[230, 25, 75], [60, 180, 75], [67, 99, 216], [245, 130, 49], [145, 30, 180]])
NUM_LATENT_PLOTTED = 6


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
                rrb.TimeSeriesView(name="latent neurons (world 0)", origin=Paths.LATENT_NEURONS),
                rrb.TimeSeriesView(name="training", origin=Paths.TRAIN),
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
        robot: RobotCfg,
        worlds: np.ndarray,
        gait_names: tuple[str, ...],
        config_text: str = "",
        flush_every: int = 100,
    ):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.model = model
        self.gait_names = tuple(gait_names)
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
        log = self.rec.log
        log(
            Paths.CONFIG,
            rr.TextDocument(config_text or "(no config)", media_type=rr.MediaType.MARKDOWN),
            static=True,
        )
        log(Paths.ROBOT, rr.TextDocument(json.dumps(robot.to_dict(), default=str)), static=True)
        meta = {
            "version": FORMAT_VERSION,
            "worlds": [int(w) for w in worlds],
            "gaits": list(self.gait_names),
            "commands": list(COMMAND_LABELS),
        }
        log(Paths.META, rr.TextDocument(json.dumps(meta)), static=True)
        log(
            Paths.GROUND,
            rr.Boxes3D(centers=[[0, 0, -0.005]], half_sizes=[[10, 10, 0.005]], colors=[[80, 90, 105]]),
            static=True,
        )
        meshes = body_meshes(model)
        offsets = display_offsets(len(worlds))
        for k in range(len(worlds)):
            # each world drawn at its own grid cell, as in the browser lab; body transforms are relative to it
            log(Paths.world(k), rr.Transform3D(translation=offsets[k]), static=True)
            for b, mesh in meshes.items():
                colors = getattr(mesh.visual, "vertex_colors", None)
                log(
                    Paths.body(k, self.names[b]),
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
                    self.rec.log(f"{Paths.TRAIN}/{k}", rr.Scalars(float(v)))
            self.rec.reset_time()

    def log_tsne(self, sim_time: float, emb: Embedding) -> None:
        if not self.enabled:
            return
        with self.lock:
            self.rec.set_time("sim_time", duration=sim_time)
            classes = sorted(set(emb.labels))
            colors = PALETTE[[classes.index(lab) % len(PALETTE) for lab in emb.labels]]
            self.rec.log(Paths.TSNE, rr.Points2D(emb.points, labels=emb.labels, colors=colors))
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
        idx = [rr.TimeColumn("sim_time", duration=np.array([f.t for f in frames]))]
        its = [f.iteration for f in frames]
        if all(i is not None for i in its):
            idx.append(rr.TimeColumn("iteration", sequence=np.array(its)))
        send = self.rec.send_columns

        def scalars(path: str, values) -> None:
            send(path, indexes=idx, columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=np.float64)))

        qpos = np.stack([f.qpos for f in frames])  # (T, K, nq)
        n_t, n_k = qpos.shape[:2]
        poses = self.kin(qpos.reshape(n_t * n_k, -1))
        xpos = poses.xpos.reshape(n_t, n_k, -1, 3)
        xquat = wxyz_to_xyzw(poses.xquat).reshape(n_t, n_k, -1, 4)
        gait_of = {g: i for i, g in enumerate(self.gait_names)}
        for k in range(n_k):
            for b in range(1, self.model.nbody):
                send(
                    Paths.body(k, self.names[b]),
                    indexes=idx,
                    columns=rr.Transform3D.columns(translation=xpos[:, k, b], quaternion=xquat[:, k, b]),
                )
            scalars(Paths.series("qpos", k), qpos[:, k])
            scalars(Paths.series("gait", k), [gait_of.get(f.gait[k], -1) for f in frames])
            for kind in ("command", "velocity", "torques", "contacts"):
                scalars(Paths.series(kind, k), np.stack([getattr(f, kind)[k] for f in frames]))
            if all(f.latents is not None for f in frames):
                lat = np.stack([f.latents[k] for f in frames])
                scalars(Paths.series("latents", k), lat)
                if k == 0:
                    for u in range(min(NUM_LATENT_PLOTTED, lat.shape[1])):
                        scalars(f"{Paths.LATENT_NEURONS}/unit_{u}", lat[:, u])
        scalars(Paths.STEP, [f.step for f in frames])
        scalars(Paths.ITERATION, [np.nan if f.iteration is None else f.iteration for f in frames])
        for name in dict.fromkeys(n for f in frames for n in f.rewards):
            scalars(Paths.reward(name), [f.rewards.get(name, np.nan) for f in frames])
        for key in dict.fromkeys(n for f in frames for n in f.status):
            scalars(Paths.status(key), [f.status.get(key, np.nan) for f in frames])
        self.rec.flush()
        self.frames += len(frames)

    def flush(self) -> None:
        """Write what is buffered now (a reader then sees every frame so far)."""
        with self.lock:
            if self.enabled:
                self._flush()
            self.rec.flush()

    def close(self) -> None:
        with self.lock:
            if self.enabled:
                self._flush()
            self.enabled = False
            self.rec.flush()
            self.rec.disconnect()


def fresh_session_path(run_dir: Path) -> Path:
    """`run_dir/session.rrd`, after moving an earlier one aside to session.<n>.rrd (a resumed run keeps it)."""
    rrd = Path(run_dir) / "session.rrd"
    if rrd.exists():
        n = 1
        while (rrd.parent / f"session.{n}.rrd").exists():
            n += 1
        rrd.rename(rrd.parent / f"session.{n}.rrd")
    return rrd
