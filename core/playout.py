"""A play-out buffer that turns bursty frames into a steady stream.

While training, the sim produces frames in bursts: ~24 env steps in half a second of rollout, then
nothing for the PPO update (~0.3 s). A viewer that shows the newest frame stalls in every update. The
buffer instead plays the frames back on its own clock, a little behind the newest, at the rate sim time is
being produced, and interpolates between the two frames around the play-out time. So every viewer tick
shows a new pose and motion stays smooth across the update, at the cost of a delay: `lag_s`, or longer
when the source says its updates take longer (`expect_gap`), up to MAX_LAG_S.
"""

from __future__ import annotations

import threading
from collections import deque
from dataclasses import replace

import numpy as np

from .frames import Frame

RESET_JUMP = 0.3
"""a world whose base moves further than this between two frames was reset: snap, do not sweep [m]"""
GAP_MARGIN = 1.25
"""the lag covers the longest recent gap in production (a PPO update) by this factor"""
MAX_LAG_S = 30.0
"""the lag never grows beyond this, however long an update takes [s of wall clock]"""


class PlayoutBuffer:
    def __init__(self, lag_s: float = 0.6, max_frames: int = 400):
        self.lag_s = lag_s
        """how far behind the newest frame play-out runs at least [s of wall clock]"""
        self.gaps: deque[float] = deque(maxlen=3)
        """the last few gaps in production the source announced (its updates' durations) [s]"""
        self.frames: deque[Frame] = deque(maxlen=max_frames)
        self._arrivals: deque[tuple[float, float]] = deque(maxlen=200)
        """(wall time, sim time) of recent arrivals: the production rate"""
        self._lock = threading.Lock()
        self.play_t: float | None = None
        self._shown_t: float | None = None
        self.count = 0

    def push(self, frame: Frame, now: float) -> None:
        with self._lock:
            if self.frames and frame.t <= self.frames[-1].t:  # the stream restarted: start over
                self.frames.clear()
                self.play_t = self._shown_t = None
            self.frames.append(frame)
            self._arrivals.append((now, frame.t))
            self.count += 1

    def expect_gap(self, seconds: float) -> None:
        """The source went `seconds` without producing a frame (a policy with memory can take seconds per
        update): play-out falls that far behind, so the page keeps moving through the next such gap."""
        with self._lock:
            self.gaps.append(float(seconds))

    def lag(self) -> float:
        """How far behind the newest frame play-out aims to run [s of wall clock]."""
        return min(max(self.lag_s, GAP_MARGIN * max(self.gaps, default=0.0)), MAX_LAG_S)

    def rate(self) -> float:
        """Sim seconds produced per wall second over the recent arrivals (1.0 until known)."""
        if len(self._arrivals) < 2:
            return 1.0
        (w0, s0), (w1, s1) = self._arrivals[0], self._arrivals[-1]
        return (s1 - s0) / (w1 - w0) if w1 - w0 > 1e-3 else 1.0

    def sample(self, dt_wall: float) -> Frame | None:
        """Advance play-out by `dt_wall` seconds of wall clock; the frame to show, or None if nothing new."""
        with self._lock:
            if not self.frames:
                return None
            newest = self.frames[-1].t
            rate = self.rate()
            lag = self.lag() * rate  # the lag in sim seconds
            target = newest - lag
            if self.play_t is None or self.play_t < target - 2 * lag:
                self.play_t = max(target, self.frames[0].t)  # start, or far behind: catch up at once
            else:
                # run at the production rate, steered gently towards the target lag (gaps and bursts even out)
                gain = float(np.clip(1.0 + (target - self.play_t) / max(lag, 1e-6), 0.5, 1.5))
                self.play_t += dt_wall * rate * gain
            self.play_t = min(self.play_t, newest)
            if self.play_t == self._shown_t:
                return None  # nothing new (paused): the last pose is already on screen
            while len(self.frames) >= 2 and self.frames[1].t <= self.play_t:
                self.frames.popleft()
            a = self.frames[0]
            b = self.frames[1] if len(self.frames) > 1 else a
            self._shown_t = self.play_t
            return interpolate(a, b, self.play_t)


def interpolate(a: Frame, b: Frame, t: float) -> Frame:
    """The pose between frames a and b at sim time t (positions lerped, quaternions nlerped)."""
    if b.t <= a.t or t <= a.t:
        return a
    if t >= b.t:
        return b
    alpha = (t - a.t) / (b.t - a.t)
    q = a.qpos + alpha * (b.qpos - a.qpos)
    qa, qb = a.qpos[:, 3:7], b.qpos[:, 3:7]
    qb = np.where(np.sum(qa * qb, axis=1, keepdims=True) < 0, -qb, qb)  # the short way round
    quat = qa + alpha * (qb - qa)
    q[:, 3:7] = quat / np.linalg.norm(quat, axis=1, keepdims=True)
    jumped = np.linalg.norm(b.qpos[:, :3] - a.qpos[:, :3], axis=1) > RESET_JUMP
    q[jumped] = b.qpos[jumped]
    return replace(a, t=t, qpos=q)
