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
from .format import APP_ID, FORMAT_VERSION, Paths, part_path, session_parts, wxyz_to_xyzw

MIN_FREE_BYTES = 64 * 1024 * 1024
"""below this much free disk the recorder stops, with one warning, and the session goes on"""
PALETTE = np.array([[230, 25, 75], [60, 180, 75], [67, 99, 216], [245, 130, 49], [145, 30, 180]])
NUM_LATENT_PLOTTED = 6
PARTS = 4
"""a size cap is kept in this many files: a full one starts the next, and the oldest but the first go"""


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
    """A frame sink writing one session; call `close()` at the end (a kill still leaves what was flushed).

    `rate_hz` keeps at most that many frames per simulated second (None: every step). `max_bytes` bounds
    the session on disk: it is written in parts of `max_bytes / PARTS` (`session.rrd`, `session_part2.rrd`,
    …, each a whole recording that rerun opens alone), and when the parts pass `max_bytes` the oldest ones
    after the first are deleted (the session's start and its latest frames stay; `thinned` counts them).
    """

    def __init__(
        self,
        path: Path,
        model: mujoco.MjModel,
        robot: RobotCfg,
        worlds: np.ndarray,
        gait_names: tuple[str, ...],
        config_text: str = "",
        flush_every: int = 100,
        rate_hz: float | None = None,
        max_bytes: float | None = None,
        terrain: dict | None = None,
        grid=None,
    ):
        """`terrain`: the ground's spec (core.terrain.terrain_spec), None on a preset; `grid`: that ground
        built (the env's), else it is rebuilt from the spec when the first tile is logged."""
        if rate_hz is not None and not rate_hz > 0:
            raise ValueError(f"the recording rate must be positive [Hz], got {rate_hz}")
        if max_bytes is not None and not max_bytes > 0:
            raise ValueError(f"the recording size cap must be positive, got {max_bytes} bytes")
        self.first = Path(path)
        self.first.parent.mkdir(parents=True, exist_ok=True)
        self.model = model
        self.robot = robot
        self.worlds = np.asarray(worlds)
        self.config_text = config_text
        self.gait_names = tuple(gait_names)
        self.terrain = terrain
        self._tiles_logged: set[tuple[int, int]] = set()
        self._grid = grid
        self.names = [
            mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) or f"body{b}" for b in range(model.nbody)
        ]
        self.kin = Kinematics(model)  # body transforms relative to each world's grid cell
        self.meshes = body_meshes(model)
        """each body's mesh, logged into every part"""
        self.flush_every = flush_every
        self.rate_hz = rate_hz
        self.max_bytes = max_bytes
        self._next_t = -np.inf
        self.buf: list[Frame] = []
        self.lock = threading.Lock()
        self.enabled = True
        self.frames = 0
        self.parts: list[Path] = []
        self.thinned = 0
        """parts deleted to keep the session under `max_bytes`"""
        self._open(self.first)

    def _stop(self, why: str) -> None:
        """Stop recording for good, with one warning; the session goes on without it."""
        if self.enabled:
            self.enabled = False
            warnings.warn(f"recording to {self.path} stopped: {why}; the session goes on", stacklevel=3)

    @property
    def path(self) -> Path:
        """the part being written now"""
        return self.parts[-1]

    def size_bytes(self) -> int:
        return sum(p.stat().st_size for p in self.parts if p.exists())

    def describe(self) -> str:
        """The status panel's line: size, files, and what was thinned or stopped."""
        mb = self.size_bytes() / 1e6
        text = f"{mb:,.1f} MB" + (f" in {len(self.parts)} files" if len(self.parts) > 1 else "")
        if self.thinned:
            text += f" ({self.thinned} older removed)"
        return text if self.enabled else text + ", stopped"

    def _open(self, path: Path) -> None:
        self.rec = rr.RecordingStream(APP_ID)
        self.rec.save(str(path), default_blueprint=blueprint())
        self.parts.append(path)
        self._log_static()

    def _roll(self) -> None:
        """Start the next part; drop the oldest parts but the first while the session is over its cap."""
        self.rec.flush()
        self.rec.disconnect()
        self._open(part_path(self.first, len(self.parts) + self.thinned + 1))
        while len(self.parts) > 2 and self.size_bytes() > self.max_bytes:
            self.parts.pop(1).unlink(missing_ok=True)
            self.thinned += 1

    def _log_static(self) -> None:
        log = self.rec.log
        log(
            Paths.CONFIG,
            rr.TextDocument(self.config_text or "(no config)", media_type=rr.MediaType.MARKDOWN),
            static=True,
        )
        log(Paths.ROBOT, rr.TextDocument(json.dumps(self.robot.to_dict(), default=str)), static=True)
        meta = {
            "version": FORMAT_VERSION,
            "worlds": [int(w) for w in self.worlds],
            "gaits": list(self.gait_names),
            "commands": list(COMMAND_LABELS),
            "part": len(self.parts),
            "rate_hz": self.rate_hz,
            "terrain": self.terrain,
        }
        log(Paths.META, rr.TextDocument(json.dumps(meta)), static=True)
        log(
            Paths.GROUND,
            rr.Boxes3D(centers=[[0, 0, -0.005]], half_sizes=[[10, 10, 0.005]], colors=[[80, 90, 105]]),
            static=True,
        )
        meshes = self.meshes
        # on a terrain grid each world walks where it is, on its tile; on a preset they stand side by side
        offsets = display_offsets(len(self.worlds)) * (self.terrain is None)
        self._tiles_logged = set()
        for k in range(len(self.worlds)):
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
        if self.rate_hz is not None:
            if frame.t < self._next_t - 1e-9:
                return
            self._next_t = frame.t + 1.0 / self.rate_hz
        with self.lock:
            self.buf.append(frame)
            if len(self.buf) >= self.flush_every:
                self._guarded(self._flush)

    def _guarded(self, fn) -> None:
        """Run a write; a failing one (a full disk, a dead writer thread) stops the recording, not the session."""
        try:
            fn()
        except Exception as e:
            self._stop(f"{type(e).__name__}: {e}")

    def log_iteration(self, iteration: int, metrics: dict[str, float]) -> None:
        if not self.enabled:
            return

        def write() -> None:
            self.rec.set_time("iteration", sequence=iteration)
            for k, v in metrics.items():
                if np.isfinite(v):
                    self.rec.log(f"{Paths.TRAIN}/{k}", rr.Scalars(float(v)))
            self.rec.reset_time()

        with self.lock:
            self._guarded(write)

    def log_tsne(self, sim_time: float, emb: Embedding) -> None:
        if not self.enabled:
            return

        def write() -> None:
            self.rec.set_time("sim_time", duration=sim_time)
            classes = sorted(set(emb.labels))
            colors = PALETTE[[classes.index(lab) % len(PALETTE) for lab in emb.labels]]
            self.rec.log(Paths.TSNE, rr.Points2D(emb.points, labels=emb.labels, colors=colors))
            self.rec.reset_time()

        with self.lock:
            self._guarded(write)

    def _flush(self) -> None:
        frames, self.buf = self.buf, []
        if not frames:
            return
        if shutil.disk_usage(self.path.parent).free < MIN_FREE_BYTES:
            self._stop("the disk is nearly full")
            return
        # a full part gives way to the next before these frames, so no part is ever left without frames
        if self.max_bytes is not None and self.path.stat().st_size >= self.max_bytes / PARTS:
            self._roll()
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
        if all(f.tiles is not None for f in frames):
            for k in range(n_k):
                scalars(Paths.series("tile", k), np.stack([f.tiles[k] for f in frames]))
            self._log_tiles({tuple(int(x) for x in f.tiles[k]) for f in frames for k in range(n_k)})
        scalars(Paths.STEP, [f.step for f in frames])
        scalars(Paths.ITERATION, [np.nan if f.iteration is None else f.iteration for f in frames])
        for name in dict.fromkeys(n for f in frames for n in f.rewards):
            scalars(Paths.reward(name), [f.rewards.get(name, np.nan) for f in frames])
        for key in dict.fromkeys(n for f in frames for n in f.status):
            scalars(Paths.status(key), [f.status.get(key, np.nan) for f in frames])
        self.rec.flush()
        self.frames += len(frames)

    def _log_tiles(self, tiles: set[tuple[int, int]]) -> None:
        """The ground under the shown worlds, as meshes of the tiles they stood on (a grid's whole ground is
        millions of cells; replays rebuild it from the spec in the meta entry)."""
        from ..terrain import grid_from_spec

        new = tiles - self._tiles_logged
        if not new:
            return
        if self._grid is None:
            self._grid = grid_from_spec(self.terrain)
        for r, c in sorted(new):
            verts, faces = self._grid.tile_mesh(r, c)
            self.rec.log(
                f"{Paths.TERRAIN}/tile_{r}_{c}",
                rr.Mesh3D(vertex_positions=verts, triangle_indices=faces, albedo_factor=[0.55, 0.6, 0.65]),
                static=True,
            )
        self._tiles_logged |= new

    def flush(self) -> None:
        """Write what is buffered now (a reader then sees every frame so far)."""
        with self.lock:
            if self.enabled:
                self._guarded(self._flush)
            if self.enabled:
                self._guarded(self.rec.flush)

    def close(self) -> None:
        with self.lock:
            if self.enabled:
                self._guarded(self._flush)
            was = self.enabled
            self.enabled = False
            try:
                self.rec.flush()
                self.rec.disconnect()
            except Exception as e:
                if was:
                    warnings.warn(f"recording to {self.path} could not be finished: {e}", stacklevel=2)


def fresh_session_path(run_dir: Path) -> Path:
    """`run_dir/session.rrd`, after moving an earlier one (and its parts) aside to session.<n>.rrd (a resumed
    run keeps it)."""
    rrd = Path(run_dir) / "session.rrd"
    if rrd.exists():
        n = 1
        while (rrd.parent / f"session.{n}.rrd").exists():
            n += 1
        moved = rrd.parent / f"session.{n}.rrd"
        for p in session_parts(rrd)[1:]:
            p.rename(part_path(moved, int(p.stem.rpartition("_part")[2])))
        rrd.rename(moved)
    return rrd
