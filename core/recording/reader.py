"""Reading a session back: the same frames, the robot, the t-SNE snapshots; a truncated file gives what it holds."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...robots import RobotCfg, get_robot
from ..commands import COMMAND_LABELS
from ..frames import Embedding, Frame
from .format import Paths, RecordingError, session_parts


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
    terrain: dict | None = None
    """the ground's spec (core.terrain.terrain_spec), None on a preset"""

    @property
    def grid(self):
        """The recorded terrain grid, rebuilt from its spec (None on a preset)."""
        from ..terrain import grid_from_spec

        return grid_from_spec(self.terrain)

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
    """Everything a session recorded, across its parts (session_part2.rrd, …); a truncated file gives what
    it holds."""
    from rerun.chunk import RrdReader

    from ..gaits import gait_names_for

    path = Path(path)
    if not path.is_file():
        raise RecordingError(f"{path}: no such recording")
    chunks = []
    for part in session_parts(path):
        try:
            chunks += list(RrdReader(part).stream())
        except Exception as e:
            raise RecordingError(f"{part} is not a readable rerun recording ({e})") from None
    robot, meta, config = None, {}, ""
    series: dict[tuple[str, str], dict[int, np.ndarray]] = {}
    tsne: list[tuple[float, Embedding]] = []
    for ch in chunks:
        ep = ch.entity_path
        if ep in (Paths.ROBOT, Paths.META, Paths.CONFIG):
            text = _text(ch)
            try:
                if ep == Paths.ROBOT:
                    robot = _robot_from(text)
                elif ep == Paths.META:
                    meta = json.loads(text)
            except (ValueError, TypeError) as e:
                raise RecordingError(f"{path}: its {ep} entry is unreadable ({e})") from None
            if ep == Paths.CONFIG:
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

    shown = np.array(meta.get("worlds", worlds))
    fallback_gait = _default_gait(gait_names)
    has_lat = all(("latents", str(w)) in series for w in worlds)
    has_gait = all(("gait", str(w)) in series for w in worlds)
    has_tile = all(("tile", str(w)) in series for w in worlds)
    frames = []
    for i, ti in enumerate(times):
        it = scalar("iteration", "", ti)
        gait_idx = stack("gait", ti, 1)[:, 0] if has_gait else np.full(len(worlds), -1)
        frames.append(
            Frame(
                t=ti * 1e-9,
                step=int(scalar("step", "", ti, i)),
                worlds=shown,
                qpos=stack("qpos", ti, 0),
                command=stack("command", ti, len(COMMAND_LABELS)).astype(np.float32),
                gait=[gait_names[int(g)] if 0 <= g < len(gait_names) else fallback_gait for g in gait_idx],
                velocity=stack("velocity", ti, 3).astype(np.float32),
                torques=stack("torques", ti, n_j).astype(np.float32),
                contacts=np.nan_to_num(stack("contacts", ti, n_f)) > 0.5,
                rewards={r: scalar("rewards", r, ti) for r in rewards},
                latents=stack("latents", ti, 0).astype(np.float32) if has_lat else None,
                iteration=None if np.isnan(it) else int(it),
                status={s: scalar("status", s, ti) for s in status},
                tiles=np.nan_to_num(stack("tile", ti, 2)).astype(np.int64) if has_tile else None,
            )
        )
    if not frames:
        raise RecordingError(f"{path} holds no frames")
    tsne.sort(key=lambda e: e[0])
    return Recording(path, robot, frames, tsne, gait_names, config, meta.get("terrain"))


def _default_gait(names: tuple[str, ...]) -> str:
    return "trot" if "trot" in names else names[0]
