"""The lab's GUI panels: live uPlot charts, the training panel and the t-SNE scatter."""

from __future__ import annotations

import time
from collections import deque
from typing import TYPE_CHECKING

import numpy as np
import plotly.graph_objects as go
import viser
import viser.uplot as uplot

from ..core.frames import Frame
from .lab import Change
from .tsne import Embedding, TsneWorker

if TYPE_CHECKING:
    from .viewer import ClientState, Viewer

LEGS = ("FL", "FR", "RL", "RR")
JOINTS = ("hip", "thigh", "calf")
COLORS = (
    "#e6194b",
    "#3cb44b",
    "#4363d8",
    "#f58231",
    "#911eb4",
    "#42d4f4",
    "#f032e6",
    "#bfef45",
    "#fabed4",
    "#469990",
    "#dcbeff",
    "#9a6324",
)
NUM_LATENT = 6
MAX_POINTS = 100


def clamped(value: object, low: float, high: float, fallback: float) -> float:
    """A number from a page, held to [low, high]; `fallback` for one that is not a finite number (a page is
    never trusted: a crafted message can carry NaN, inf or a string)."""
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return fallback
    return float(np.clip(v, low, high)) if np.isfinite(v) else fallback


def _series(names: list[str], dashed: set[int] = frozenset()) -> tuple:
    out = [uplot.Series(label="t [s]")]
    for i, n in enumerate(names):
        s = uplot.Series(label=n, stroke=COLORS[i % len(COLORS)], width=1.5)
        if i in dashed:
            s["dash"] = [6, 4]
        out.append(s)
    return tuple(out)


class Plots:
    """One page's charts; `update(history, world)` redraws them for that page's selected world."""

    def __init__(self, gui: viser.GuiApi, reward_names: list[str]):
        self.reward_names = list(reward_names)
        z = (np.zeros(2),)
        self.charts: dict[str, viser.GuiUplotHandle] = {}
        with gui.add_folder("Plots", expand_by_default=False):
            self.charts["rewards"] = gui.add_uplot(
                z * (1 + len(self.reward_names)),
                _series(self.reward_names),
                title="reward terms [1/s]",
                aspect=1.6,
            )
            names = ["vx cmd", "vx", "vy cmd", "vy", "yaw cmd", "yaw"]
            self.charts["tracking"] = gui.add_uplot(
                z * 7, _series(names, {0, 2, 4}), title="commanded vs actual", aspect=1.6
            )
            for leg in LEGS:
                self.charts[leg] = gui.add_uplot(
                    z * 4, _series([f"{leg} {j}" for j in JOINTS]), title=f"{leg} torques [N·m]", aspect=2.2
                )
            self.charts["latents"] = gui.add_uplot(
                z * (1 + NUM_LATENT),
                _series([f"unit {i}" for i in range(NUM_LATENT)]),
                title="latent neurons (last hidden layer)",
                aspect=1.6,
            )
        self.units: np.ndarray | None = None

    def update(self, history: deque[Frame], k: int) -> None:
        frames = list(history)
        # at most MAX_POINTS per series: a software-rendered page redraws every chart on each update
        frames = frames[:: max(1, int(np.ceil(len(frames) / MAX_POINTS)))]
        if len(frames) < 2:
            return
        t = np.array([f.t for f in frames])
        rew = [np.array([f.rewards.get(n, 0.0) for f in frames]) for n in self.reward_names]
        self.charts["rewards"].data = (t, *rew)
        cmd = np.stack([f.command[k, :3] for f in frames])
        vel = np.stack([f.velocity[k] for f in frames])
        self.charts["tracking"].data = (t, cmd[:, 0], vel[:, 0], cmd[:, 1], vel[:, 1], cmd[:, 2], vel[:, 2])
        tau = np.stack([f.torques[k] for f in frames]).reshape(len(frames), 4, 3)
        for i, leg in enumerate(LEGS):
            self.charts[leg].data = (t, tau[:, i, 0], tau[:, i, 1], tau[:, i, 2])
        lat = [f.latents[k] for f in frames if f.latents is not None]
        if len(lat) == len(frames):
            lat = np.stack(lat)
            if self.units is None or self.units.max() >= lat.shape[1]:
                self.units = pick_units(lat, NUM_LATENT)
            self.charts["latents"].data = (t, *(lat[:, u] for u in self.units))


def pick_units(latents: np.ndarray, n: int) -> np.ndarray:
    """The n most active units (by variance over time), so the plot shows neurons that do something."""
    var = latents.var(axis=0)
    return np.sort(np.argsort(var)[::-1][:n])


class TrainingPanel:
    def __init__(self, viewer: Viewer, st: ClientState):
        self.viewer, self.st = viewer, st

    def build(self) -> None:
        gui, h, lab = self.st.client.gui, self.st.handles, self.viewer.lab
        with gui.add_folder("Training"):
            h["status"] = gui.add_markdown(self.status_text())
            # not animated: the moving stripes restyle the page every frame (main thread 16% → 12% busy)
            h["progress"] = gui.add_progress_bar(0.0, animated=False)
            h["save checkpoint"] = gui.add_button("save checkpoint", disabled=lab.trainer is None)
            # "(none)" first: the page never picks a checkpoint until the user does
            options = ["(none)", *lab.checkpoints()]
            h["checkpoint"] = gui.add_dropdown("checkpoint", options, initial_value="(none)")

        @h["save checkpoint"].on_click
        def _(_):
            def reply(r):
                ok = not isinstance(r, Exception)
                self.st.client.add_notification(
                    "checkpoint saved" if ok else "save failed",
                    str(r),
                    color="green" if ok else "red",
                    auto_close_seconds=5,
                )
                self.refresh_choices()

            lab.queue.put(Change("save", reply=reply))

        @h["checkpoint"].on_update
        def _(_):
            if self.st.syncing or h["checkpoint"].value == "(none)":
                return

            def reply(r):
                if isinstance(r, Exception):
                    self.st.client.add_notification("checkpoint failed to load", str(r), color="red")
                else:
                    self.st.client.add_notification(
                        "playing checkpoint", str(r), color="green", auto_close_seconds=5
                    )

            lab.queue.put(Change("checkpoint", value=h["checkpoint"].value, reply=reply))

        last_refresh = [time.perf_counter()]

        def tick():
            # written only when changed: each write re-renders the panel, which a software-WebGL page
            # repaints (measured: 7.3-8.1 fps with these writes at 5 Hz, 9.6 without)
            text = self.status_text()
            if h["status"].content != text:
                h["status"].content = text
            s = lab.train_stats
            done = round(100.0 * (s.fraction_done if s and lab.mode == "train" else 1.0), 1)
            if h["progress"].value != done:
                h["progress"].value = done
            if time.perf_counter() - last_refresh[0] > 5.0:  # new checkpoints appear as training saves them
                last_refresh[0] = time.perf_counter()
                self.refresh_choices()

        self.st.handles["_training_tick"] = tick

    def refresh_choices(self) -> None:
        h = self.st.handles
        opts = ["(none)", *self.viewer.lab.checkpoints()]
        if tuple(h["checkpoint"].options) == tuple(opts):
            return
        self.st.syncing = True
        h["checkpoint"].options = opts
        self.st.syncing = False

    def status_text(self) -> str:
        lab = self.viewer.lab
        s = lab.train_stats
        if lab.mode == "play" or s is None:
            src = lab.policy.checkpoint if lab.policy else "training starts…"
            return f"**mode** {lab.mode}  \n**policy** `{src}`"
        return (
            f"**mode** training  \n**iteration** {s.iteration}  \n**env steps/s** {s.steps_per_s:,.0f}  \n"
            f"**mean reward** {s.mean_reward:.2f}  \n**mean episode length** {s.mean_episode_length:.0f}"
        )


class TsnePanel:
    """A plotly scatter of t-SNE'd latents, refreshed on a button press and optionally every N seconds."""

    def __init__(self, worker: TsneWorker):
        self.worker = worker
        self.handles: list[viser.GuiPlotlyHandle] = []
        self.clients: list[viser.ClientHandle] = []
        worker.on_result = self._show
        worker.on_error = self._error
        self.auto_every: float = 0.0
        self.last_auto = 0.0

    def build(self, gui: viser.GuiApi, client: viser.ClientHandle) -> None:
        with gui.add_folder("t-SNE"):
            button = gui.add_button("refresh t-SNE")
            auto = gui.add_slider("t-SNE every [s]", 0, 60, 5, 0)
            plot = gui.add_plotly(self.figure(self.worker.last), aspect=1.0)
        self.handles.append(plot)
        self.clients.append(client)

        @button.on_click
        def _(_):
            if not self.worker.request():
                client.add_notification("t-SNE", "an embedding is already running", auto_close_seconds=3)

        @auto.on_update
        def _(_):
            self.auto_every = clamped(auto.value, 0.0, 60.0, 0.0)

    def tick(self, now: float) -> None:
        if self.auto_every > 0 and now - self.last_auto > self.auto_every:
            self.last_auto = now
            self.worker.request()

    @staticmethod
    def figure(emb: Embedding | None) -> go.Figure:
        fig = go.Figure()
        if emb is not None:
            labels = np.array(emb.labels)
            for lab in sorted(set(emb.labels)):
                m = labels == lab
                fig.add_trace(
                    go.Scatter(  # SVG: at most 600 points, and the page keeps one WebGL context
                        x=emb.points[m, 0], y=emb.points[m, 1], mode="markers", name=lab, marker={"size": 5}
                    )
                )
        fig.update_layout(
            margin={"l": 10, "r": 10, "t": 30, "b": 10}, title="latents (t-SNE)", legend={"orientation": "h"}
        )
        return fig

    def _show(self, emb: Embedding) -> None:
        fig = self.figure(emb)
        for h in list(self.handles):
            try:
                h.figure = fig
            except Exception:
                self.handles.remove(h)

    def _error(self, e: Exception) -> None:
        for c in list(self.clients):
            try:
                c.add_notification("t-SNE", str(e), color="yellow", auto_close_seconds=5)
            except Exception:
                self.clients.remove(c)
