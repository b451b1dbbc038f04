"""One page of the browser lab: its selected world, camera follow, controls and panels, and what the lab
sends a page alone (its camera, the drive script)."""

from __future__ import annotations

import base64
import ctypes
import functools
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import viser
from viser import _messages

from .panels import Plots, StatusPanel

STATIC = Path(__file__).resolve().parents[2] / "static"
"""the page-side code the lab serves"""
CAMERA_SETTLE_S = 3.0
"""a page that just loaded still reports viser's initial camera (offset 3, 3, 3) for a moment after the
lab first placed it; its reports count as a user's orbit only after this long [s]"""
CAMERA_SAME_M = 0.05
"""a page's camera offset within this of ours is ours, not a user's orbit [m] (the page may report between
our look-at and position messages, while the robot moved a frame's distance)"""

DRIVE_HINT = "keys: W/S A/D Q/E drive the selected world, 1–6 pick a gait, space pauses; or a gamepad"


@functools.cache
def drive_script_html() -> str:
    """static/drive.js as a snippet the page runs once: viser shows HTML but runs no <script> in it, so
    the script rides on an image that fails to load."""
    code = base64.b64encode((STATIC / "drive.js").read_bytes()).decode("ascii")
    return (
        '<img alt="" src="data:image/gif;base64,AA==" style="display:none" '
        f"onerror=\"if(!window.leglabDrive){{eval(atob('{code}'))}}\">"
    )


@functools.cache
def _malloc_trim():
    try:
        return ctypes.CDLL("libc.so.6").malloc_trim
    except (OSError, AttributeError):  # not glibc
        return None


def release_freed_memory() -> None:
    """Hand memory freed by a page that left back to the OS (glibc keeps it in its arenas otherwise).

    Measured: 120 pages coming and going raised the lab's resident memory by about 0.8 MB each, none of it
    live Python objects; after `malloc_trim` it fell back below where it started.
    """
    trim = _malloc_trim()
    if trim is not None:
        trim(0)


def follow_camera(client: viser.ClientHandle, look_at: np.ndarray, position: np.ndarray) -> None:
    """Move a page's camera, 30 times a second per page.

    viser's `camera.look_at` and `camera.position` setters recompute the camera's orientation on the
    server each time, about 0.6 ms apiece: with eight pages that was 80% of the viewer thread's time (260 ms
    of CPU per second, measured) and the training thread waited on it. The page reports its camera back
    after it moves, so the server's copy stays current without that work: send viser's own two messages.
    """
    conn = getattr(client, "_websock_connection", None)
    if conn is None or not hasattr(_messages, "SetCameraLookAtMessage"):  # another viser: the public way
        client.camera.look_at, client.camera.position = look_at, position
        return
    conn.queue_message(_messages.SetCameraLookAtMessage(tuple(map(float, look_at))))
    conn.queue_message(_messages.SetCameraPositionMessage(tuple(map(float, position))))


@dataclass
class ClientState:
    client: viser.ClientHandle
    world: int = 0
    """the selected shown world (an index into the source's `worlds`)"""
    follow: bool = True
    all_worlds: bool = False
    """the page's scope control: its changes go to every world"""
    handles: dict = field(default_factory=dict)
    plots: Plots | None = None
    status: StatusPanel | None = None
    curriculum: viser.GuiPlotlyHandle | None = None
    """the terrain curriculum panel (level histogram per type, mean level), on a curriculum grid"""
    path_handle: object = None
    camera_placed: bool = False
    camera_offset: np.ndarray = field(default_factory=lambda: np.array([-1.0, -1.4, 0.7]))
    """camera position minus the followed trunk [m]: ours at first, then the page's own after a user moves it"""
    camera_seen: float = 0.0
    """wall time [s] of the page's last camera report taken (viser's update_timestamp); at placement,
    CAMERA_SETTLE_S ahead, so the page's reports count as its user's only from then on"""
    camera_synced: bool = False
    """the page has reported our offset once: until then a report is viser's initial pose arriving late
    (seen on a loaded machine more than CAMERA_SETTLE_S after placement), not a user's orbit"""
    last_user_change: float = 0.0
    synced: dict = field(default_factory=dict)
    """the source's values as the last refresh wrote them, per label"""
    fresh: bool = True
    """a page whose panels were never drawn: it gets the last frame's even while the source is idle"""
    allowed: bool = True
    """whether this page may change anything (see access.py); the server checks it on every change"""
    controls: list = field(default_factory=list)
    """(Control, handle) of the source's controls, to enable them when the page is let in"""
    last_refusal_notice: float = 0.0
    loading: object = None
    """the "starting" notification, removed when the page's first frame and panels are sent"""

    def take_camera_report(self, position, look_at, stamp: float) -> None:
        """The page reported its camera: a user's orbit or zoom keeps its offset from then on, once the page
        has shown ours (before that, a different offset is viser's initial pose)."""
        self.camera_seen = stamp
        offset = np.asarray(position, float) - np.asarray(look_at, float)
        if not (np.all(np.isfinite(offset)) and np.linalg.norm(offset) > 1e-3):
            return
        moved = np.linalg.norm(offset - self.camera_offset) > CAMERA_SAME_M
        if not self.camera_synced:
            self.camera_synced = not moved
        elif moved:
            self.camera_offset = offset

    def notify_refusal(self, title: str, body: str) -> None:
        """A red notification, at most two a second: a page that floods refusals gets no flood back."""
        now = time.perf_counter()
        if now - self.last_refusal_notice > 0.5:
            self.last_refusal_notice = now
            self.client.add_notification(title, body, color="red", auto_close_seconds=5)

    def refresh(self, label: str, value, force: bool = False) -> None:
        """Write `value` to the control only when it moved since the last refresh (or `force`).

        Writing an unchanged value raced a user's edit that viser had taken in but not yet passed to our
        callback, and put the old value back (the first vx change of `bench --browser` was lost so).
        The write's own callback carries no client, which is how the callbacks tell it from a user's.
        """
        if label in self.handles and (force or self.synced.get(label) != value):
            self.synced[label] = value
            self.handles[label].value = value
