"""Replay: rebuild frames from a `session.rrd` and play them through the same viewer as the live lab."""

from __future__ import annotations

import re
import threading
import time
from pathlib import Path

import numpy as np

from ..core.frames import Frame
from ..core.gaits import GAIT_NAMES


class RecordingError(ValueError):
    """A file that is not a readable leglab recording; the message names the file."""


def _column(chunk, name: str):
    rb = chunk.to_record_batch()
    return rb.column(name) if name in rb.schema.names else None


def read_recording(path: Path) -> tuple[str, list[Frame]]:
    """(robot id, frames in sim-time order) from a recording; a truncated file gives what it holds."""
    from rerun.chunk import RrdReader

    path = Path(path)
    if not path.is_file():
        raise RecordingError(f"{path}: no such recording")
    try:
        chunks = list(RrdReader(path).stream())
    except Exception as e:
        raise RecordingError(f"{path} is not a readable rerun recording ({e})") from None
    robot = None
    series: dict[str, dict[int, np.ndarray]] = {}
    for ch in chunks:
        ep = ch.entity_path
        if ep == "/leglab/robot":
            text = _column(ch, "TextDocument:text")[0].as_py()
            robot = str(text[0] if isinstance(text, list) else text)
            continue
        m = re.fullmatch(r"/(state/qpos|command|velocity|torques|latents)/w(\d+)|/rewards/(.+)", ep)
        if not m or ch.is_static:
            continue
        t = _column(ch, "sim_time")
        vals = _column(ch, "Scalars:scalars")
        if t is None or vals is None:
            continue
        key = m.group(1) + f"/{m.group(2)}" if m.group(1) else "rewards/" + m.group(3)
        store = series.setdefault(key, {})
        for ti, v in zip(t.cast("int64").to_numpy(), vals, strict=True):
            store[int(ti)] = np.asarray(v.values, dtype=np.float64)
    if robot is None or not any(k.startswith("state/qpos/") for k in series):
        raise RecordingError(f"{path} is a rerun file but not a leglab session (no robot or qpos)")
    worlds = sorted(int(k.rsplit("/", 1)[1]) for k in series if k.startswith("state/qpos/"))
    times = sorted(set.intersection(*(set(series[f"state/qpos/{w}"]) for w in worlds)))
    rewards = sorted(k.split("/", 1)[1] for k in series if k.startswith("rewards/"))

    def stack(kind: str, ti: int, width: int) -> np.ndarray:
        return np.stack([series.get(f"{kind}/{w}", {}).get(ti, np.full(width, np.nan)) for w in worlds])

    frames = []
    has_lat = all(f"latents/{w}" in series for w in worlds)
    for i, ti in enumerate(times):
        frames.append(
            Frame(
                t=ti * 1e-9,
                step=i,
                worlds=np.array(worlds),
                qpos=stack("state/qpos", ti, 0),
                command=stack("command", ti, 5).astype(np.float32),
                gait=[GAIT_NAMES[2]] * len(worlds),
                velocity=stack("velocity", ti, 3).astype(np.float32),
                torques=stack("torques", ti, 12).astype(np.float32),
                contacts=np.zeros((len(worlds), 4), bool),
                rewards={r: float(series[f"rewards/{r}"].get(ti, np.array([np.nan]))[0]) for r in rewards},
                latents=stack("latents", ti, 0).astype(np.float32) if has_lat else None,
            )
        )
    if not frames:
        raise RecordingError(f"{path} holds no frames")
    return robot, frames


class Replay:
    """Plays frames into a sink at real time × speed; pause, seek (by sim time) and speed are thread-safe."""

    def __init__(self, frames: list[Frame], push):
        self.frames = frames
        self.times = np.array([f.t for f in frames])
        self.push = push
        self.index = 0
        self.speed = 1.0
        self.paused = threading.Event()
        self._seek: float | None = None
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True, name="leglab-replay")

    @property
    def duration(self) -> float:
        return float(self.times[-1] - self.times[0])

    @property
    def t(self) -> float:
        return float(self.times[self.index] - self.times[0])

    def seek(self, t: float) -> None:
        self._seek = float(np.clip(t, 0.0, self.duration))

    def start(self) -> None:
        self.thread.start()

    def stop(self) -> None:
        self._stop.set()
        self.thread.join(timeout=2)

    def _run(self) -> None:
        clock = time.perf_counter()
        sim0 = self.times[self.index]
        was_paused = False
        while not self._stop.is_set():
            if self._seek is not None:
                self.index = int(np.searchsorted(self.times, self.times[0] + self._seek))
                self.index = min(self.index, len(self.frames) - 1)
                self._seek = None
                self.push(self.frames[self.index])
                clock, sim0 = time.perf_counter(), self.times[self.index]
            if self.paused.is_set():
                if not was_paused:  # the view may have skipped this frame's panels: show where we stopped
                    self.push(self.frames[self.index])
                was_paused = True
                clock, sim0 = time.perf_counter(), self.times[self.index]
                time.sleep(0.02)
                continue
            was_paused = False
            target = sim0 + (time.perf_counter() - clock) * self.speed
            i = int(np.searchsorted(self.times, target, side="right") - 1)
            if i >= len(self.frames) - 1:  # loop at the end
                i = 0
                clock, sim0 = time.perf_counter(), self.times[0]
            if i != self.index:
                self.index = max(i, 0)
                self.push(self.frames[self.index])
            time.sleep(1 / 60)
