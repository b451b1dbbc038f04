"""The session recording: frames in, a rerun `.rrd` out, and the same frames back. One owner of the format.

What a recording holds, by entity path (`Paths` names each once; the writer and the reader both use it):
- static: the config (markdown), the robot (its config with the MJCF inlined, so any robot replays), the
  meta (shown worlds, gait names, command labels, format version), a ground box and each body's mesh;
- per frame, on the `sim_time` timeline (and `iteration` while training): each body's transform (rerun's
  xyzw quaternions), qpos (so a replay is exact), commands, gait, measured velocity, torques, foot
  contacts, latents, reward terms, the frame's step and iteration, and the training status;
- events: t-SNE snapshots (`Points2D` with labels) on `sim_time`, training metrics on `iteration`.

Per-frame series are buffered and sent with `send_columns` about once a second (an `rr.log` call costs
about 64 µs).
"""

from __future__ import annotations

import json
import shutil
import threading
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from ..robots import RobotCfg, get_robot
from .commands import COMMAND_LABELS
from .frames import Embedding, Frame, Kinematics, display_offsets

APP_ID = "leglab"
FORMAT_VERSION = 2
"""1: qpos, commands, velocity, torques, latents, rewards; 2 adds gait, contacts, status, t-SNE, meta"""
MIN_FREE_BYTES = 64 * 1024 * 1024
"""below this much free disk the recorder stops, with one warning, and the session goes on"""
PALETTE = np.array([[230, 25, 75], [60, 180, 75], [67, 99, 216], [245, 130, 49], [145, 30, 180]])
NUM_LATENT_PLOTTED = 6


class RecordingError(ValueError):
    """A file that is not a readable leglab recording; the message names the file."""


class Paths:
    """Every entity path of the format."""

    CONFIG = "/config"
    ROBOT = "/leglab/robot"
    """the robot id (format 1), or its config as JSON with the MJCF inlined (format 2)"""
    META = "/leglab/meta"
    GROUND = "/world/ground"
    TSNE = "/tsne"
    TRAIN = "/train"
    STEP = "/frame/step"
    ITERATION = "/frame/iteration"
    LATENT_NEURONS = "/latent_neurons"
    PER_WORLD = ("qpos", "command", "gait", "velocity", "torques", "contacts", "latents")
    """per-world series: /state/<kind>/w<k> for qpos, /<kind>/w<k> for the rest"""

    @staticmethod
    def world(k: int) -> str:
        return f"/world/w{k}"

    @staticmethod
    def body(k: int, name: str) -> str:
        return f"/world/w{k}/{name}"

    @staticmethod
    def series(kind: str, k: int) -> str:
        return f"/state/qpos/w{k}" if kind == "qpos" else f"/{kind}/w{k}"

    @staticmethod
    def reward(name: str) -> str:
        return f"/rewards/{name}"

    @staticmethod
    def status(key: str) -> str:
        return f"/status/{key}"

    @classmethod
    def parse(cls, path: str) -> tuple[str, str] | None:
        """(kind, key) of a per-frame series: ('qpos', '3'), ('rewards', 'collision'), ('step', '')…"""
        if path == cls.STEP:
            return "step", ""
        if path == cls.ITERATION:
            return "iteration", ""
        head, _, last = path.rpartition("/")
        if head == "/state/qpos" and last.startswith("w"):
            return "qpos", last[1:]
        if head.lstrip("/") in cls.PER_WORLD and last.startswith("w") and last[1:].isdigit():
            return head.lstrip("/"), last[1:]
        if head in ("/rewards", "/status"):
            return head.lstrip("/"), last
        return None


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


# -- reading -----------------------------------------------------------------------------------------
@dataclass
class Recording:
    path: Path
    robot: RobotCfg
    frames: list[Frame]
    """in sim-time order"""
    tsne: list[tuple[float, Embedding]] = field(default_factory=list)
    """(sim time [s], snapshot) in time order"""
    gait_names: tuple[str, ...] = ()
    config_text: str = ""

    @property
    def reward_names(self) -> list[str]:
        return list(dict.fromkeys(n for f in self.frames[:1] for n in f.rewards))


def _column(chunk, name: str):
    rb = chunk.to_record_batch()
    return rb.column(name) if name in rb.schema.names else None


def _text(chunk) -> str:
    text = _column(chunk, "TextDocument:text")[0].as_py()
    return str(text[0] if isinstance(text, list) else text)


def _robot_from(text: str) -> RobotCfg:
    try:
        d = json.loads(text)
    except json.JSONDecodeError:
        return get_robot(text)  # format 1: the robot's id
    return RobotCfg.from_dict(d)


def read_recording(path: Path) -> Recording:
    """Everything a session recorded; a truncated file gives what it holds."""
    from rerun.chunk import RrdReader

    from .gaits import gait_names_for

    path = Path(path)
    if not path.is_file():
        raise RecordingError(f"{path}: no such recording")
    try:
        chunks = list(RrdReader(path).stream())
    except Exception as e:
        raise RecordingError(f"{path} is not a readable rerun recording ({e})") from None
    robot, meta, config = None, {}, ""
    series: dict[tuple[str, str], dict[int, np.ndarray]] = {}
    tsne: list[tuple[float, Embedding]] = []
    for ch in chunks:
        ep = ch.entity_path
        if ep in (Paths.ROBOT, Paths.META, Paths.CONFIG):
            text = _text(ch)
            if ep == Paths.ROBOT:
                robot = _robot_from(text)
            elif ep == Paths.META:
                meta = json.loads(text)
            else:
                config = text
            continue
        t = _column(ch, "sim_time")
        if ep == Paths.TSNE and t is not None:
            pos, labels = _column(ch, "Points2D:positions"), _column(ch, "Points2D:labels")
            for ti, p, lab in zip(
                t.cast("int64").to_numpy(), pos.to_pylist(), labels.to_pylist(), strict=True
            ):
                tsne.append(
                    (ti * 1e-9, Embedding(np.array(p, np.float32).reshape(-1, 2), [str(x) for x in lab]))
                )
            continue
        key = Paths.parse(ep)
        vals = _column(ch, "Scalars:scalars")
        if key is None or ch.is_static or t is None or vals is None:
            continue
        store = series.setdefault(key, {})
        for ti, v in zip(t.cast("int64").to_numpy(), vals, strict=True):
            store[int(ti)] = np.asarray(v.values, dtype=np.float64)
    worlds = sorted(int(k) for kind, k in series if kind == "qpos")
    if robot is None or not worlds:
        raise RecordingError(f"{path} is a rerun file but not a leglab session (no robot or qpos)")
    gait_names = tuple(meta.get("gaits") or gait_names_for(robot.num_feet))
    times = sorted(set.intersection(*(set(series["qpos", str(w)]) for w in worlds)))
    rewards = [k for kind, k in series if kind == "rewards"]
    status = [k for kind, k in series if kind == "status"]
    n_j, n_f = robot.num_joints, robot.num_feet

    def stack(kind: str, ti: int, width: int) -> np.ndarray:
        return np.stack([series.get((kind, str(w)), {}).get(ti, np.full(width, np.nan)) for w in worlds])

    def scalar(kind: str, key: str, ti: int, default=np.nan) -> float:
        v = series.get((kind, key), {}).get(ti)
        return default if v is None else float(v[0])

    has_lat = all(("latents", str(w)) in series for w in worlds)
    has_gait = all(("gait", str(w)) in series for w in worlds)
    frames = []
    for i, ti in enumerate(times):
        it = scalar("iteration", "", ti)
        gait_idx = stack("gait", ti, 1)[:, 0] if has_gait else np.full(len(worlds), -1)
        frames.append(
            Frame(
                t=ti * 1e-9,
                step=int(scalar("step", "", ti, i)),
                worlds=np.array(meta.get("worlds", worlds)),
                qpos=stack("qpos", ti, 0),
                command=stack("command", ti, len(COMMAND_LABELS)).astype(np.float32),
                gait=[
                    gait_names[int(g)] if 0 <= g < len(gait_names) else _default_gait(gait_names)
                    for g in gait_idx
                ],
                velocity=stack("velocity", ti, 3).astype(np.float32),
                torques=stack("torques", ti, n_j).astype(np.float32),
                contacts=np.nan_to_num(stack("contacts", ti, n_f)) > 0.5,
                rewards={r: scalar("rewards", r, ti) for r in rewards},
                latents=stack("latents", ti, 0).astype(np.float32) if has_lat else None,
                iteration=None if np.isnan(it) else int(it),
                status={s: scalar("status", s, ti) for s in status},
            )
        )
    if not frames:
        raise RecordingError(f"{path} holds no frames")
    tsne.sort(key=lambda e: e[0])
    return Recording(path, robot, frames, tsne, gait_names, config)


def _default_gait(names: tuple[str, ...]) -> str:
    return "trot" if "trot" in names else names[0]
