"""Replay, a frame source: a recording's frames on a clock, with pause, seek and speed.

The frames are those the live session recorded (core.recording reads them back field by field), so the
viewer shows the same gaits, contacts, panels and t-SNE snapshots as it showed live.
"""

from __future__ import annotations

import threading
import time

import numpy as np

from ...core.commands import COMMAND_LABELS, COMMANDS, Control, frame_values
from ...core.frames import Embedding, Frame, LatestFrame
from ...core.recording import Recording
from .source import Change, Status, clamped, training_fields, training_progress
from .terrain_view import replay_histogram


class ReplaySource:
    """Plays a recording into a one-slot mailbox at real time × speed; pause, seek and speed are thread-safe."""

    def __init__(self, recording: Recording):
        self.recording = recording
        self.robot = recording.robot
        self.frames = recording.frames
        self.worlds = np.asarray(self.frames[0].worlds)
        self.reward_names = recording.reward_names
        self.times = np.array([f.t for f in self.frames])
        self.mailbox = LatestFrame()
        self._grid = None
        # the recorded mean terrain level per iteration (a curriculum session's status); frames never change
        self._levels = {
            f.iteration: f.status["mean_level"]
            for f in self.frames
            if f.iteration is not None and np.isfinite(f.status.get("mean_level", np.nan))
        }
        self.index = 0
        self.speed = 1.0
        self.paused = threading.Event()
        self._seek: float | None = None
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True, name="leglab-replay")

    @property
    def terrain(self):
        """The recorded terrain grid, rebuilt once from its spec (None on a preset ground)."""
        if self._grid is None and self.recording.terrain:
            self._grid = self.recording.grid
        return self._grid

    def curriculum(self):
        """The shown worlds' levels per type at the latest frame, and the recorded mean level per iteration."""
        grid = self.terrain
        if grid is None or self.recording.terrain.get("name") != "grid":
            return None
        upto = self.frames[: self.index + 1]
        return replay_histogram(grid, upto), list(self._levels), list(self._levels.values())

    @property
    def duration(self) -> float:
        return float(self.times[-1] - self.times[0])

    @property
    def t(self) -> float:
        return float(self.times[self.index] - self.times[0])

    def seek(self, t: float) -> None:
        self._seek = float(np.clip(t, 0.0, self.duration))

    # -- the frame-source protocol -------------------------------------------------------------------
    def start(self) -> None:
        self.thread.start()

    def shutdown(self) -> None:
        self._stop.set()
        if self.thread.is_alive():
            self.thread.join(timeout=2)

    def sample(self, dt_wall: float) -> Frame | None:
        return self.mailbox.take()

    def controls(self) -> list[Control]:
        timeline = [
            Control("Pause", "checkbox", default=self.paused.is_set(), folder="Timeline"),
            Control(
                "time", "slider", 0.0, max(self.duration, 0.02), 0.02, 0.0, folder="Timeline", refreshed=True
            ),
            Control("speed", "slider", 0.1, 4.0, 0.1, self.speed, folder="Timeline"),
        ]
        # the recorded commands, read-only: a replay changes nothing
        labels = (*COMMAND_LABELS, *(f.measured for f in COMMANDS if f.measured))
        shown = [
            Control(label, "number", step=0.01, folder="Recorded commands", refreshed=True)
            for label in labels
        ]
        return timeline + shown + [Control("gait", "text", folder="Recorded commands", refreshed=True)]

    def control_values(self, frame: Frame, k: int) -> dict[str, float | str]:
        return frame_values(frame, k) | {"time": round(float(frame.t - self.times[0]), 2)}

    def apply(self, change: Change) -> None:
        if change.label == "Pause":
            self.paused.set() if change.value else self.paused.clear()
        elif change.label == "speed":
            self.speed = clamped(change.value, 0.1, 4.0, self.speed)
        elif change.label == "time":
            t = clamped(change.value, 0.0, self.duration, -1.0)
            if t >= 0:  # not a number: nothing to seek to
                self.seek(t)
        elif change.reply is not None:
            change.reply(ValueError(f"a replay cannot change {change.label!r}"))

    def status(self, frame: Frame | None) -> Status:
        s = frame.status if frame is not None else {}
        fields = {"mode": "replay", "robot": self.robot.name, "file": f"`{self.recording.path.name}`"}
        return Status(fields | training_fields(s), training_progress(s))

    def embedding(self) -> Embedding | None:
        """The last t-SNE snapshot taken at or before the replay's time."""
        now = self.times[self.index]
        shown = None
        for t, emb in self.recording.tsne:
            if t > now + 1e-9:
                break
            shown = emb
        return shown

    def notices(self) -> list[tuple[str, str]]:
        return []

    # -- the clock -----------------------------------------------------------------------------------
    def _run(self) -> None:
        clock = time.perf_counter()
        sim0 = self.times[self.index]
        was_paused = False
        push = self.mailbox
        while not self._stop.is_set():
            if self._seek is not None:
                self.index = int(np.searchsorted(self.times, self.times[0] + self._seek))
                self.index = min(self.index, len(self.frames) - 1)
                self._seek = None
                push(self.frames[self.index])
                clock, sim0 = time.perf_counter(), self.times[self.index]
            if self.paused.is_set():
                if not was_paused:  # the view may have skipped this frame's panels: show where we stopped
                    push(self.frames[self.index])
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
                push(self.frames[self.index])
            time.sleep(1 / 60)
