"""What the viewer shows, whatever it comes from: the frame-source protocol.

Live training, live play (both `Lab`) and a recording (`ReplaySource`) are sources. The viewer asks a
source for frames, for the controls to build, for what the refreshed controls show at a frame, for the
status panel and the latest t-SNE snapshot, and hands it every change a page makes. It has one code
path and never asks which source it shows.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from ...core.commands import Control
from ...core.frames import Embedding, Frame
from ...robots import RobotCfg


@dataclass
class Change:
    """A page's change, queued for the source to apply (on its own thread)."""

    label: str
    """the control's label ('vx', 'Reset', 'checkpoint', 'time', …)"""
    value: float | str | bool = 0.0
    worlds: np.ndarray | None = None
    """the worlds it is for: the page's selected world; None for every world ('apply to all')"""
    reply: Callable[[object], None] | None = None
    """called with the applied value, or with the exception"""
    queued_at: float = field(default_factory=time.perf_counter)
    applied_at: float | None = None
    """perf_counter when the source applied (or refused) it; None until then"""
    result: object = None
    """what applying it gave: the value written (clamped), or the exception that refused it"""


@dataclass
class Status:
    fields: dict[str, str]
    """shown as '**key** value' lines"""
    progress: float = 100.0
    """[%] of the training budget, or 100"""
    checkpoints: list[str] | None = None
    """what the `checkpoint` dropdown offers (files under the runs folder), if the source has one"""


class FrameSource(Protocol):
    robot: RobotCfg
    worlds: np.ndarray
    """(K,) the shown worlds' ids"""
    reward_names: list[str]

    def start(self) -> None: ...

    def shutdown(self) -> None: ...

    def sample(self, dt_wall: float) -> Frame | None:
        """The frame to show after `dt_wall` seconds of wall clock, or None if nothing is new."""

    paused: threading.Event
    """set while the source is paused: every frame it sends then is one to show in full"""

    def controls(self) -> list[Control]:
        """Every control a page gets, in order, each in its folder."""

    def control_values(self, frame: Frame, k: int) -> dict[str, float | str]:
        """What the refreshed controls show for shown world k at this frame."""

    def apply(self, change: Change) -> None:
        """Queue a page's change; the reply says what was applied."""

    def status(self, frame: Frame | None) -> Status: ...

    def embedding(self) -> Embedding | None:
        """The t-SNE snapshot to show now."""

    def notices(self) -> list[tuple[str, str]]:
        """(title, body) messages for every page since the last call."""


def clamped(value: object, low: float, high: float, fallback: float) -> float:
    """A number from a page, held to [low, high]; `fallback` for one that is not a finite number (a page is
    never trusted: a crafted message can carry NaN, inf or a string)."""
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return fallback
    return float(np.clip(v, low, high)) if np.isfinite(v) else fallback


def training_fields(status: dict[str, float]) -> dict[str, str]:
    """The status panel's lines for a training status (a frame's, or the latest iteration's)."""
    if not np.isfinite(status.get("iteration", np.nan)):
        return {}
    out = {
        "iteration": str(int(status["iteration"])),
        "env steps/s": f"{status.get('steps_per_s', np.nan):,.0f}",
        "mean reward": f"{status.get('mean_reward', np.nan):.2f}",
        "mean episode length": f"{status.get('mean_episode_length', np.nan):.0f}",
    }
    if status.get("stage", 0) > 0:
        out["curriculum stage"] = str(int(status["stage"]))
    return out


def training_progress(status: dict[str, float]) -> float:
    """[%] of the training budget done, 100 when there is none."""
    return round(float(np.nan_to_num(100.0 * status.get("fraction_done", 1.0), nan=100.0)), 1)
