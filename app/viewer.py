"""The browser lab: a viser server showing the frame stream, with per-client controls and plots.

The scene (robots, ground, trails) is shared by every page; each page has its own GUI, selected world,
camera follow and plots. Callbacks only queue `Change`s for the sim thread.
"""

from __future__ import annotations

import socket
import threading
import time
import warnings
from collections import deque
from dataclasses import dataclass, field

import numpy as np
import viser
from mjviser import ViserMujocoScene

from ..core.env import yaw_of
from ..core.frames import COMMAND_LABELS, Frame, Kinematics, LatestFrame, display_offsets
from ..core.playout import PlayoutBuffer
from .display import display_model, setup_scene
from .lab import Change, Lab
from .panels import Plots, TrainingPanel, TsnePanel, clamped

# a page can close between our snapshot of the clients and our message to it; viser warns, nothing breaks
warnings.filterwarnings("ignore", message=r"Queued a \w+ on a closed connection")

MAX_TRAIL_STEP = 0.5
"""longest trail segment drawn [m]; at the panel rate a walking robot moves well under this"""
PANEL_HZ = 5.0
"""rate of the trails, paths, plots and panels: each redraw costs a software-WebGL page (measured: 16
robots at 30 Hz, 9 fps without plots and trails, 3 fps with plots at 10 Hz)"""
TRAIL_S = 3.0
"""seconds of base and foot trajectory drawn behind each shown world"""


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
                f"cannot listen on {host}:{port} ({e.strerror}); is another lab running? "
                f"pick another port with --port"
            ) from None


@dataclass
class ClientState:
    client: viser.ClientHandle
    world: int = 0
    follow: bool = True
    syncing: bool = False
    """True while the server writes GUI values, so their callbacks do not echo back as changes"""
    handles: dict = field(default_factory=dict)
    plots: Plots | None = None
    path_handle: object = None
    camera_placed: bool = False
    last_user_change: float = 0.0
    synced: dict = field(default_factory=dict)
    """the sim's values (commands, replay time) as the last refresh wrote them, per label"""

    def refresh(self, label: str, value, force: bool = False) -> None:
        """Write `value` to the control only when it moved since the last refresh (or `force`).

        Writing an unchanged value raced a user's edit that viser had taken in but not yet passed to our
        callback, and put the old value back (the first vx change of `bench --browser` was lost so).
        """
        if force or self.synced.get(label) != value:
            self.synced[label] = value
            self.handles[label].value = value


class Viewer:
    def __init__(
        self,
        lab: Lab | None = None,
        host: str = "127.0.0.1",
        port: int = 8080,
        rate: float = 30.0,
        replay: tuple[str, list[Frame]] | None = None,
    ):
        """Show a live `lab`, or a recording: `replay` = (robot id, frames) from `read_recording`."""
        check_port(host, port)
        self.lab = lab
        self.rate = rate
        self.server = viser.ViserServer(host=host, port=port, verbose=False)
        self.url = f"http://{host}:{self.server.get_port()}"
        if lab is not None:
            robot = lab.env.robot
            k = len(lab.stream.worlds)
            # every step goes to the play-out buffer, which evens out the PPO update's gap
            self.buffer = PlayoutBuffer()
            self.sink = lab.stream.add_sink(lambda f: self.buffer.push(f, time.perf_counter()))
            self.reward_names = [n for n, _, _ in lab.env.reward_terms]
            self.replay = None
        else:
            from ..robots import get_robot
            from .replay import Replay

            robot = get_robot(replay[0])
            k = replay[1][0].qpos.shape[0]
            self.reward_names = list(replay[1][0].rewards)
            self.mailbox = LatestFrame()  # the replay clock pushes the frame to show
            self.replay = Replay(replay[1], self.mailbox)
        self.num_shown = k
        model = display_model(robot)
        self.scene = ViserMujocoScene(self.server, model, k)
        setup_scene(self.server)
        self.scene.camera_tracking_enabled = False  # each page follows its own world instead
        self.offsets = display_offsets(k)
        self.kin = Kinematics(model, robot.foot_sites, self.offsets)
        self.history: deque[Frame] = deque(maxlen=int(10 * rate))
        self.trails: deque[np.ndarray] = deque(maxlen=int(TRAIL_S * PANEL_HZ))
        """(K, 3) base positions at the trail rate, drawn as lines"""
        self.foot_trails: deque[np.ndarray] = deque(maxlen=int(TRAIL_S * rate))
        """(K, 4, 3) foot positions at the stream rate, drawn as dots: swing arcs and footholds show"""
        self.poses: deque[Frame] = deque(maxlen=int(TRAIL_S * PANEL_HZ))
        """frames at the trail rate, for the commanded-vs-actual path"""
        self.clients: dict[int, ClientState] = {}
        self.clients_lock = threading.Lock()
        self.frames_shown = 0
        self.errors = 0
        self.last_error = ""
        self.trail_handle = self.server.scene.add_line_segments(
            "/trails", np.zeros((1, 2, 3)), (90, 160, 255), thickness=1.5, thickness_units="screen"
        )
        # dots, not lines: a software-WebGL page drew 1120 trail segments at 9.6 fps, none at 15.4 (measured)
        self.foot_handle = self.server.scene.add_point_cloud(
            "/foot_trails", np.zeros((1, 3)), (60, 110, 200), point_size=0.012, point_shape="circle"
        )
        self.tsne = TsnePanel(lab.tsne) if lab is not None else None
        if lab is not None and lab.recorder is not None:  # t-SNE snapshots go into the recording too
            show, rec = lab.tsne.on_result, lab.recorder

            def show_and_record(emb):
                show(emb)
                rec.log_tsne(lab.stream.step * lab.env.dt, emb.points, emb.labels)

            lab.tsne.on_result = show_and_record
        self.server.on_client_connect(self._on_connect)
        self.server.on_client_disconnect(self._on_disconnect)
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._loop, daemon=True, name="leglab-viewer")

    # -- clients -----------------------------------------------------------------------------------
    def _on_connect(self, client: viser.ClientHandle) -> None:
        st = ClientState(client)
        try:
            self._build_gui(st)
        except Exception:  # a page that leaves while its GUI is built
            return
        with self.clients_lock:
            self.clients[client.client_id] = st

    def _on_disconnect(self, client: viser.ClientHandle) -> None:
        with self.clients_lock:
            self.clients.pop(client.client_id, None)

    def _targets(self, st: ClientState) -> np.ndarray:
        if st.handles["apply to all"].value:
            return np.arange(self.lab.env.num_envs)
        return np.array([int(self.lab.stream.worlds[st.world])])

    def _build_gui(self, st: ClientState) -> None:
        if self.replay is not None:
            self._build_replay_gui(st)
            return
        gui, h, lab = st.client.gui, st.handles, self.lab
        with gui.add_folder("Playback"):
            h["Pause"] = gui.add_checkbox("Pause", lab.paused.is_set())
            h["Step"] = gui.add_button("Step")
            h["Reset"] = gui.add_button("Reset")
            h["speed"] = gui.add_slider("speed", 0.1, 4.0, 0.1, lab.speed)
            self._add_view_controls(st)

        @h["Pause"].on_update
        def _(_):
            lab.paused.set() if h["Pause"].value else lab.paused.clear()

        @h["Step"].on_click
        def _(_):
            lab.step_once.set()

        @h["Reset"].on_click
        def _(_):
            self.lab.queue.put(Change("reset", self._targets(st)))

        @h["speed"].on_update
        def _(_):
            lab.speed = clamped(h["speed"].value, 0.1, 4.0, lab.speed)

        with gui.add_folder("Commands"):
            for ctl in lab.env.command.controls():
                if ctl.kind == "slider":
                    h[ctl.label] = gui.add_slider(ctl.label, ctl.low, ctl.high, ctl.step, float(ctl.default))
                else:
                    h[ctl.label] = gui.add_dropdown(ctl.label, ctl.options, initial_value=str(ctl.default))
                h[ctl.label].on_update(self._command_cb(st, ctl.label))
            h["apply to all"] = gui.add_checkbox("apply to all", False)
            h["vx actual"] = gui.add_number("vx actual", 0.0, step=0.01, disabled=True)
        self._sync_commands(st, force=True)
        TrainingPanel(self, st).build()
        st.plots = Plots(gui, self.reward_names)
        self.tsne.build(gui, st.client)

    def _add_view_controls(self, st: ClientState) -> None:
        """This page's `world` selector and `camera follow` toggle (live and replay alike)."""
        gui, h = st.client.gui, st.handles
        h["world"] = gui.add_slider(
            "world", 0, max(self.num_shown - 1, 1), 1, 0, disabled=self.num_shown <= 1
        )
        h["camera follow"] = gui.add_checkbox("camera follow", True)

        @h["world"].on_update
        def _(_):
            st.world = round(clamped(h["world"].value, 0, self.num_shown - 1, st.world))
            if self.replay is None:
                self._sync_commands(st, force=True)

        @h["camera follow"].on_update
        def _(_):
            st.follow = bool(h["camera follow"].value)

    def _build_replay_gui(self, st: ClientState) -> None:
        """Timeline controls and the recorded commands, read-only."""
        gui, h, rp = st.client.gui, st.handles, self.replay
        with gui.add_folder("Timeline"):
            h["Pause"] = gui.add_checkbox("Pause", rp.paused.is_set())
            h["time"] = gui.add_slider("time", 0.0, max(rp.duration, 0.02), 0.02, 0.0)
            h["speed"] = gui.add_slider("speed", 0.1, 4.0, 0.1, rp.speed)
            self._add_view_controls(st)

        @h["Pause"].on_update
        def _(_):
            rp.paused.set() if h["Pause"].value else rp.paused.clear()

        @h["time"].on_update
        def _(_):
            t = clamped(h["time"].value, 0.0, rp.duration, -1.0)
            if t < 0:  # not a number: nothing to seek to
                return
            # skip only the echo of our own refresh: a seek typed while the stream thread refreshes is real
            if st.syncing and abs(t - st.synced.get("time", -1.0)) < 1e-6:
                return
            rp.seek(t)

        @h["speed"].on_update
        def _(_):
            rp.speed = clamped(h["speed"].value, 0.1, 4.0, rp.speed)

        with gui.add_folder("Recorded commands"):
            for label in COMMAND_LABELS:
                h[label] = gui.add_number(label, 0.0, step=0.01, disabled=True)
            h["vx actual"] = gui.add_number("vx actual", 0.0, step=0.01, disabled=True)
        st.plots = Plots(gui, self.reward_names)

    def _command_cb(self, st: ClientState, label: str):
        def cb(event) -> None:
            handle = st.handles[label]
            # the stream loop refreshes the controls from the sim (another thread): skip only the events of
            # that refresh itself, never a user's change that arrives meanwhile
            if st.syncing and self._shows_sim_value(st, label, handle.value):
                return
            st.last_user_change = time.perf_counter()
            requested = handle.value

            def reply(applied) -> None:
                if isinstance(applied, Exception):
                    st.client.add_notification(
                        "command rejected", str(applied), color="red", auto_close_seconds=5
                    )
                # clamped on the server: show what the sim uses, unless the user has typed on since; writing
                # then replaced their next value before its callback read it (a lost change, seen in a test)
                elif applied != requested and handle.value == requested:
                    st.syncing = True
                    handle.value = applied
                    st.syncing = False

            self.lab.queue.put(Change("command", self._targets(st), label, requested, reply))

        return cb

    def _shows_sim_value(self, st: ClientState, label: str, value) -> bool:
        v = self.lab.env.command.value(int(self.lab.stream.worlds[st.world]), label)
        return v == value if isinstance(v, str) else abs(float(value) - v) < 1e-3

    def _sync_commands(self, st: ClientState, force: bool = False) -> None:
        """Show the selected world's command in this page's sliders where the sim's value has changed (a
        resample, a change applied)."""
        w = int(self.lab.stream.worlds[st.world])
        st.syncing = True
        try:
            for label in (*COMMAND_LABELS, "gait"):
                v = self.lab.env.command.value(w, label)
                st.refresh(label, v if isinstance(v, str) else round(v, 4), force)
        finally:
            st.syncing = False

    # -- the stream loop ---------------------------------------------------------------------------
    def start(self) -> None:
        self.thread.start()
        if self.replay is not None:
            self.replay.start()

    def stop(self) -> None:
        self._stop.set()
        if self.thread.is_alive():
            self.thread.join(timeout=5)
        if self.replay is not None:
            self.replay.stop()
        else:
            self.lab.stream.remove_sink(self.sink)
        self.server.stop()

    def _loop(self) -> None:
        period = 1.0 / self.rate
        slow_every = max(int(self.rate / PANEL_HZ), 1)
        tick = 0
        last = next_tick = time.perf_counter()
        while not self._stop.is_set():
            t0 = time.perf_counter()
            # ticks on a fixed schedule, so the average rate is `rate` whatever each tick costs
            next_tick = max(next_tick + period, t0 - period)
            frame = self.mailbox.take() if self.lab is None else self.buffer.sample(t0 - last)
            last = t0
            if frame is not None:
                try:
                    # a paused replay sends only the frames it stopped or was seeked to: show all of each
                    paused = self.replay is not None and self.replay.paused.is_set()
                    self.show(frame, plots=paused or tick % slow_every == 0)
                except Exception as e:  # a page that vanished mid-update must never stop the stream
                    self.errors += 1
                    self.last_error = repr(e)
                tick += 1
            if self.lab is None:
                self._stop.wait(max(next_tick - time.perf_counter(), 0.001))
                continue
            self.tsne.tick(t0)
            while not self.lab.notices.empty():
                title, body = self.lab.notices.get()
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
            with self.clients_lock:
                clients = list(self.clients.values())
            for st in clients:
                self._show_client(st, frame, xpos, plots)
        self.server.flush()
        self.frames_shown += 1

    def _show_client(self, st: ClientState, frame: Frame, xpos: np.ndarray, plots: bool) -> None:
        k = st.world
        if st.follow:
            base = xpos[k, 1]
            cam = st.client.camera
            offset = np.asarray(cam.position) - np.asarray(cam.look_at)
            if not st.camera_placed or not np.all(np.isfinite(offset)) or np.linalg.norm(offset) < 1e-3:
                offset = np.array([-1.0, -1.4, 0.7])
                st.camera_placed = True
            cam.look_at = base
            cam.position = base + offset
        if plots:
            st.syncing = True
            st.handles["vx actual"].value = round(float(frame.velocity[k, 0]), 3)
            st.syncing = False
            self._show_paths(st)
            st.plots.update(self.history, k)
            if self.replay is not None:
                st.syncing = True
                st.refresh("time", round(self.replay.t, 2))  # a paused timeline is not rewritten under typing
                for i, label in enumerate(COMMAND_LABELS):
                    st.handles[label].value = round(float(frame.command[k, i]), 3)
                st.syncing = False
                return
            st.handles["_training_tick"]()
            if time.perf_counter() - st.last_user_change > 1.0:
                self._sync_commands(st)  # resampled commands show, but never under a user's drag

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
        # integrate the commanded body-frame velocities from where the window starts
        p = actual[0].astype(np.float64)
        yaw = float(yaw_of(frames[0].qpos[k, 3:7]))
        pts = [p.copy()]
        for a, b in zip(frames[:-1], frames[1:], strict=False):
            dt = max(b.t - a.t, 0.0)
            vx, vy, wz = a.command[k, :3]
            p[0] += (vx * np.cos(yaw) - vy * np.sin(yaw)) * dt
            p[1] += (vx * np.sin(yaw) + vy * np.cos(yaw)) * dt
            yaw += wz * dt
            pts.append(p.copy())
        pts = np.array(pts)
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
