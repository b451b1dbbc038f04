"""The browser lab: a viser server showing a frame source, with per-page controls and plots.

One code path for every source (live training, live play, replay): the source says which controls to
build, what the refreshed ones show at each frame, what the status panel says and which t-SNE snapshot
to draw, and it takes every change a page makes. The scene (robots, ground, trails) is shared by every
page; each page has its own GUI, selected world, camera follow and plots.
"""

from __future__ import annotations

import os
import socket
import threading
import time
import warnings
from collections import deque

import numpy as np
import viser
from mjviser import ViserMujocoScene

from ...core.commands import Control, commanded_path
from ...core.env import yaw_of
from ...core.frames import Frame, Kinematics, display_offsets
from .access import Access
from .clients import (
    CAMERA_SETTLE_S,
    ClientState,
    follow_camera,
    release_freed_memory,
)
from .display import display_model, setup_scene
from .page import build_page
from .panels import PlotSeries, TsnePanel
from .source import Change, FrameSource
from .terrain_view import TerrainView, curriculum_figure

# a page can close between our snapshot of the clients and our message to it; viser warns, nothing breaks
warnings.filterwarnings("ignore", message=r"Queued a \w+ on a closed connection")

MAX_TRAIL_STEP = 0.5
"""longest trail segment drawn [m]; at the panel rate a walking robot moves well under this"""
PANEL_HZ = 5.0
"""rate of the trails, paths, plots and panels: each redraw costs a software-WebGL page (measured: 16
robots at 30 Hz, 9 fps without plots and trails, 3 fps with plots at 10 Hz)"""
PANEL_MIN_HZ = 2.5
"""the panels' rate while the stream runs below its full rate for the CPU budget (see STREAM_CPU_SHARE)"""
TRAIL_S = 3.0
"""seconds of base and foot trajectory drawn behind each shown world"""
CURRICULUM_PANEL_S = 2.0
"""seconds between redraws of the curriculum panel (a plotly figure: heavier than the uPlot charts)"""
STREAM_CPU_SHARE = 0.1
"""share of the machine's CPU (all cores) the stream may use: our viewer thread and viser's event loop,
which serializes every message once per page. Beyond it the frame rate falls (to MIN_RATE at worst), so
pages do not take the training's cores: on 2 cores eight pages at 30 Hz used 0.45 cores (0.38 once the
charts skipped viser's cast) and training ran at 0.56-0.74 of its speed alone (measured)"""
MIN_RATE = 8.0
"""the stream's frame rate never falls below this [Hz], whatever the pages cost"""
RATE_WINDOW_S = 1.0
"""how often the frame rate is fitted to the budget [s of wall clock]"""
USER_QUIET_S = 1.0
"""a page's refreshed controls are not rewritten for this long after its user changed one [s]"""


def free_port(host: str = "127.0.0.1") -> int:
    """A port nobody listens on now (benches and tests start their own lab on it)."""
    with socket.socket() as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def check_port(host: str, port: int) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((host, port))
        except OSError as e:
            raise OSError(
                f"cannot listen on {host}:{port} ({e.strerror}); is another lab running? pick another port"
            ) from None


class Viewer:
    def __init__(
        self,
        source: FrameSource,
        host: str = "127.0.0.1",
        port: int = 8080,
        rate: float = 30.0,
        access: Access | None = None,
        cpu_share: float = STREAM_CPU_SHARE,
    ):
        """`rate` is the most frames per second sent; `cpu_share` of the machine's CPU bounds what sending
        them may cost (the rate falls, to MIN_RATE at worst, while the pages cost more; 1.0: no bound)."""
        check_port(host, port)
        self.source = source
        self.access = access or Access()
        self.refused = 0
        """changes refused because their page had no rights (view-only, or no token yet)"""
        self.rate = rate
        self.rate_now = rate
        """the frame rate the stream keeps now: `rate`, or less while the pages cost more than the budget"""
        self.cpu_budget = cpu_share * (os.cpu_count() or 1)
        """CPU the stream may use [cores]"""
        self.cpu_used = 0.0
        """CPU the stream used over the last window [cores]"""
        self.server = viser.ViserServer(host=host, port=port, verbose=False)
        self.url = f"http://{host}:{self.server.get_port()}"
        robot = source.robot
        k = self.num_shown = len(source.worlds)
        model = display_model(robot)
        self.scene = ViserMujocoScene(self.server, model, k)
        self.grid = getattr(source, "terrain", None)
        """the terrain grid the worlds walk on (None: a preset ground, worlds drawn side by side)"""
        setup_scene(self.server, ground=self.grid is None)
        self.scene.camera_tracking_enabled = False  # each page follows its own world instead
        self.offsets = display_offsets(k) if self.grid is None else np.zeros((k, 3))
        self.terrain_view = TerrainView(self.server, self.grid) if self.grid is not None else None
        self._curriculum_at = -1e9
        self.kin = Kinematics(model, robot.foot_sites, self.offsets)
        self.history: deque[Frame] = deque(maxlen=int(10 * rate))
        self.trails: deque[np.ndarray] = deque(maxlen=int(TRAIL_S * PANEL_HZ))
        """(K, 3) base positions at the trail rate, drawn as lines"""
        self.foot_trails: deque[np.ndarray] = deque(maxlen=int(TRAIL_S * rate))
        """(K, feet, 3) foot positions at the stream rate, drawn as dots: swing arcs and footholds show"""
        self.poses: deque[Frame] = deque(maxlen=int(TRAIL_S * PANEL_HZ))
        """frames at the trail rate, for the commanded-vs-actual path"""
        self.clients: dict[int, ClientState] = {}
        self.clients_lock = threading.Lock()
        self._departed: set[int] = set()
        """pages that left before their GUI was built (their connect callback drops them)"""
        self.frames_shown = 0
        self.streaming = threading.Event()
        """set: frames are sent; cleared, the stream sends nothing (the bench times training both ways)"""
        self.streaming.set()
        self.errors = 0
        self.last_error = ""
        self.trail_handle = self.server.scene.add_line_segments(
            "/trails", np.zeros((1, 2, 3)), (90, 160, 255), thickness=1.5, thickness_units="screen"
        )
        # dots, not lines: a software-WebGL page drew 1120 trail segments at 9.6 fps, none at 15.4 (measured)
        self.foot_handle = self.server.scene.add_point_cloud(
            "/foot_trails", np.zeros((1, 3)), (60, 110, 200), point_size=0.012, point_shape="circle"
        )
        self.tsne = TsnePanel()
        self.server.on_client_connect(self._on_connect)
        self.server.on_client_disconnect(self._on_disconnect)
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._loop, daemon=True, name="leglab-viewer")

    # -- clients -----------------------------------------------------------------------------------
    def _on_connect(self, client: viser.ClientHandle) -> None:
        st = ClientState(client, allowed=self.access.initially_allowed())
        # first of all, say what the lab is doing: a slow page can take seconds to draw the robots
        try:
            st.loading = client.add_notification(
                "leglab is starting this page", self.starting_text(), loading=True, with_close_button=False
            )
        except Exception:
            return  # the page left at once
        try:
            build_page(self, st)
            built = True
        except Exception:  # a page that leaves while its GUI is built
            built = False
        with self.clients_lock:
            # a page that left while its GUI was being built must not be kept (with its panels) for good
            if not built or client.client_id in self._departed:
                self._departed.discard(client.client_id)
                self.tsne.drop(client.client_id)
                return
            self.clients[client.client_id] = st

    def _on_disconnect(self, client: viser.ClientHandle) -> None:
        with self.clients_lock:
            if self.clients.pop(client.client_id, None) is None:
                self._departed.add(client.client_id)
            self.tsne.drop(client.client_id)
        release_freed_memory()

    def send(self, st: ClientState, ctl: Control, value) -> None:
        """Queue a page's change for the source (refused, with a notice, where the page has no rights)."""
        if not st.allowed:
            self.refused += 1
            why = "this lab is view only" if self.access.view_only else "type the lab's token first"
            st.notify_refusal(f"{ctl.label} refused", why)
            return
        worlds = None if st.all_worlds else np.array([int(self.source.worlds[st.world])])

        def reply(applied) -> None:
            if isinstance(applied, Exception):
                st.notify_refusal(f"{ctl.label} refused", str(applied)[:300])
            elif ctl.folder == "Training":  # saving or switching a policy says what it did
                st.client.add_notification(ctl.label, str(applied), color="green", auto_close_seconds=5)

        self.source.apply(Change(ctl.label, value, worlds, reply))

    @property
    def num_clients(self) -> int:
        """pages registered now (a `StreamProcess` reports its child viewer's)"""
        return len(self.clients)

    def starting_text(self) -> str:
        """What the source is doing, for a page that has no frame yet."""
        fields = self.source.status(None).fields
        what = ", ".join(f"{k} {v}" for k, v in fields.items() if k in ("mode", "robot", "policy"))
        return f"{what}; {self.num_shown} robots appear with the first sim steps".replace("`", "")

    # -- the stream loop ---------------------------------------------------------------------------
    def start(self) -> None:
        self.thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self.thread.is_alive():
            self.thread.join(timeout=5)
        self.server.stop()

    def _stream_cpu(self) -> float:
        """CPU seconds used so far by this thread and viser's event loop (its thread, where readable)."""
        used = time.thread_time()
        loop = getattr(getattr(self.server, "_websock_server", None), "_server_thread", None)
        if loop is not None and loop.ident is not None and hasattr(time, "pthread_getcpuclockid"):
            try:
                used += time.clock_gettime(time.pthread_getcpuclockid(loop.ident))
            except OSError:  # the loop's thread has ended
                pass
        return used

    def _fit_rate(self, frames: int, cpu: float, wall: float) -> None:
        """Set `rate_now` so that the stream's cost per frame, as measured over the window, fits the budget."""
        self.cpu_used = cpu / wall
        if frames == 0 or cpu <= 0.0:
            return
        affordable = self.cpu_budget / (cpu / frames)  # frames per second within the budget
        # halfway each window: a page that joins or leaves moves the rate within a few seconds, without swings
        target = min(self.rate, max(MIN_RATE, affordable))
        self.rate_now = 0.5 * self.rate_now + 0.5 * target

    def _loop(self) -> None:
        last = next_tick = next_panel = time.perf_counter()
        window = (last, self._stream_cpu(), self.frames_shown)
        while not self._stop.is_set():
            t0 = time.perf_counter()
            # ticks on a fixed schedule, so the average rate is `rate_now` whatever each tick costs
            period = 1.0 / self.rate_now
            next_tick = max(next_tick + period, t0 - period)
            streaming = self.streaming.is_set()
            frame = self.source.sample(t0 - last) if streaming else None
            last = t0
            if frame is not None:
                # panels on their own clock, slowed with the frame rate (to PANEL_MIN_HZ): at 8 Hz, eight
                # pages' panels at 5 Hz were a third of what the stream cost (measured)
                panels = self.source.paused.is_set() or t0 >= next_panel
                if panels:
                    hz = max(PANEL_MIN_HZ, PANEL_HZ * self.rate_now / self.rate)
                    next_panel = max(next_panel + 1.0 / hz, t0 - 0.5 / hz)
                try:
                    # a paused source sends only the frames it stopped or was seeked to: show all of each
                    self.show(frame, plots=panels)
                except Exception as e:  # a page that vanished mid-update must never stop the stream
                    self.errors += 1
                    self.last_error = repr(e)
            elif streaming and self.history and any(st.fresh for st in list(self.clients.values())):
                self.show(self.history[-1], plots=True)  # a new page on a paused or idle source
            if t0 - window[0] >= RATE_WINDOW_S:
                cpu = self._stream_cpu()
                self._fit_rate(self.frames_shown - window[2], cpu - window[1], t0 - window[0])
                window = (t0, cpu, self.frames_shown)
            for title, body in self.source.notices():
                for st in list(self.clients.values()):
                    st.client.add_notification(title, body, color="red")
            self._stop.wait(max(next_tick - time.perf_counter(), 0.001))

    def show(self, frame: Frame, plots: bool = True) -> None:
        xpos, xmat, _, feet = self.kin(frame.qpos)
        # a frame re-shown (a replay that paused on it) updates its panels, but is not a new point in time
        again = bool(self.history) and frame is self.history[-1]
        if not again:
            self.history.append(frame)
            self.foot_trails.append(feet)
        # trails and paths at the panel rate: resending them every frame stalls the page
        if plots and not again:
            self.trails.append(xpos[:, 1])
            self.poses.append(frame)
        if self.terrain_view is not None:
            self.terrain_view.show(frame.tiles)
        curriculum = None
        if plots and time.perf_counter() - self._curriculum_at > CURRICULUM_PANEL_S:
            curriculum = getattr(self.source, "curriculum", lambda: None)()
            if curriculum is not None:
                self._curriculum_at = time.perf_counter()
                curriculum = curriculum_figure(*curriculum)
        with self.server.atomic():
            self.scene.update_from_arrays(xpos, xmat)
            if plots and len(self.trails) >= 2:
                tr = np.stack(self.trails, axis=0)  # (T, K, 3)
                seg = np.stack([tr[:-1], tr[1:]], axis=-2).reshape(-1, 2, 3)
                # a reset teleports a world home: drop that jump rather than draw it across the scene
                seg = seg[np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1) < MAX_TRAIL_STEP]
                if len(seg):
                    self.trail_handle.points = seg.astype(np.float32)
                self.foot_handle.points = np.stack(self.foot_trails).reshape(-1, 3).astype(np.float32)
            status = series = None
            if plots:
                status = self.source.status(frame)
                self.tsne.show(self.source.embedding())
                series = PlotSeries.of(self.history, self.source.reward_names)
            with self.clients_lock:
                clients = list(self.clients.values())
            for st in clients:
                self._show_client(st, frame, xpos, status, series)
                if curriculum is not None and st.curriculum is not None:
                    st.curriculum.figure = curriculum
        self.server.flush()
        self.frames_shown += 1

    def _show_client(
        self, st: ClientState, frame: Frame, xpos: np.ndarray, status, series: PlotSeries | None = None
    ) -> None:
        k = st.world
        if st.follow:
            cam = st.client.camera
            if not st.camera_placed:
                st.camera_placed, st.camera_seen = True, time.time() + CAMERA_SETTLE_S
            elif cam.update_timestamp > st.camera_seen:
                st.take_camera_report(cam.position, cam.look_at, cam.update_timestamp)
            base = xpos[k, 1]
            follow_camera(st.client, base, base + st.camera_offset)
        if status is None:
            return
        if st.loading is not None:  # the page has its robots and panels now
            st.loading.remove()
            st.loading = None
        st.fresh = False
        self._show_paths(st)
        st.plots.update(series, k)
        st.status.update(status, st.handles.get("checkpoint"))
        # the sim's values show (a resample, a change applied, a replay's time), but never under a user's edit
        if time.perf_counter() - st.last_user_change > USER_QUIET_S:
            for label, value in self.source.control_values(frame, k).items():
                st.refresh(label, value)

    def _show_paths(self, st: ClientState) -> None:
        """The commanded path of the selected world over the trail window, beside the actual one."""
        k = st.world
        frames = list(self.poses)
        actual = np.array([f.qpos[k, :3] for f in frames]).reshape(-1, 3) + self.offsets[k]
        jumps = np.flatnonzero(np.linalg.norm(np.diff(actual, axis=0), axis=1) >= MAX_TRAIL_STEP)
        if jumps.size:  # the world was reset inside the window: draw only what came after
            actual, frames = actual[jumps[-1] + 1 :], frames[jumps[-1] + 1 :]
        if len(frames) < 2:
            return
        pts = commanded_path(frames, k, actual[0], float(yaw_of(frames[0].qpos[k, 3:7])))
        seg = np.stack([pts[:-1], pts[1:]], axis=1).astype(np.float32)
        seg_a = np.stack([actual[:-1], actual[1:]], axis=1).astype(np.float32)
        if st.path_handle is None:
            st.path_handle = (
                st.client.scene.add_line_segments(
                    "/commanded", seg, (255, 140, 0), thickness=3.0, thickness_units="screen"
                ),
                st.client.scene.add_line_segments(
                    "/actual", seg_a, (40, 220, 120), thickness=3.0, thickness_units="screen"
                ),
            )
        else:
            st.path_handle[0].points = seg
            st.path_handle[1].points = seg_a
