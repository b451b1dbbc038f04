"""The lab's GUI panels: live uPlot charts, the training panel and the t-SNE scatter."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
import plotly.graph_objects as go
import viser
import viser.uplot as uplot
from viser import _messages

from ...core.commands import COMMANDS, VELOCITY_COLUMNS
from ...core.frames import Embedding, Frame
from ...robots import RobotCfg
from .source import Status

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


def _series(names: list[str], dashed: set[int] = frozenset()) -> tuple:
    out = [uplot.Series(label="t [s]")]
    for i, n in enumerate(names):
        s = uplot.Series(label=n, stroke=COLORS[i % len(COLORS)], width=1.5)
        if i in dashed:
            s["dash"] = [6, 4]
        out.append(s)
    return tuple(out)


# sim time in seconds: uPlot's x scale is a date by default, which printed "1/1/70 12:00am" and ":06.200"
SECONDS = {"scales": {"x": uplot.Scale(time=False)}, "axes": (uplot.Axis(label="sim time [s]"), uplot.Axis())}


def set_chart_data(chart: viser.GuiUplotHandle, data: tuple[np.ndarray, ...]) -> None:
    """`chart.data = data`, without viser's per-array cast.

    viser checks each array of the tuple against three typing generics it builds anew for every check: with
    eight pages at the panel rate that was a third of the viewer thread's time (measured, py-spy). The
    server's copy of the data is never read back (each page has its own charts), so only the page's is set.
    """
    arrays = tuple(np.ascontiguousarray(x, dtype=np.float64) for x in data)
    impl = getattr(chart, "_impl", None)
    wire = getattr(getattr(impl, "gui_api", None), "_websock_interface", None)
    if wire is None or not hasattr(_messages, "GuiUpdateMessage"):  # another viser: the public way
        chart.data = arrays
        return
    if impl.removed:
        raise RuntimeError("the chart was removed")
    wire.queue_message(_messages.GuiUpdateMessage(impl.uuid, {"data": arrays}))


class Plots:
    """One page's charts; `update(history, world)` redraws them for that page's selected world."""

    def __init__(
        self,
        gui: viser.GuiApi,
        reward_names: list[str],
        robot: RobotCfg,
        latent_title: str = "latent neurons (last hidden layer)",
    ):
        self.reward_names = list(reward_names)
        self.legs = robot.legs
        self.leg_joints = [
            [j for j, leg in enumerate(robot.leg_of_joint) if leg == i] for i in range(robot.num_feet)
        ]
        short = robot.joint_short_names()
        z = (np.zeros(2),)
        self.charts: dict[str, viser.GuiUplotHandle] = {}
        with gui.add_folder("Plots", expand_by_default=False):
            self.charts["rewards"] = gui.add_uplot(
                z * (1 + len(self.reward_names)),
                _series(self.reward_names),
                title="reward terms [1/s]",
                aspect=1.6,
                **SECONDS,
            )
            names = [n for f in COMMANDS[:VELOCITY_COLUMNS] for n in (f"{f.name} cmd", f.name)]
            self.charts["tracking"] = gui.add_uplot(
                z * (1 + len(names)),
                _series(names, set(range(0, len(names), 2))),
                title="commanded vs actual",
                aspect=1.6,
                **SECONDS,
            )
            # torques grouped by the robot's own legs
            for leg, joints in zip(self.legs, self.leg_joints, strict=True):
                self.charts[leg] = gui.add_uplot(
                    z * (1 + len(joints)),
                    _series([f"{leg} {short[j]}" for j in joints]),
                    title=f"{leg} torques [N·m]",
                    aspect=2.2,
                    **SECONDS,
                )
            self.charts["latents"] = gui.add_uplot(
                z * (1 + NUM_LATENT),
                _series([f"unit {i}" for i in range(NUM_LATENT)]),
                title=latent_title,
                aspect=1.6,
                **SECONDS,
            )
        self.units: np.ndarray | None = None

    def update(self, series: PlotSeries | None, k: int) -> None:
        if series is None:
            return
        t = series.t
        set_chart_data(self.charts["rewards"], (t, *series.rewards))
        cmd, vel = series.cmd[:, k], series.vel[:, k]
        set_chart_data(
            self.charts["tracking"],
            (t, *(x for j in range(VELOCITY_COLUMNS) for x in (cmd[:, j], vel[:, j]))),
        )
        tau = series.tau[:, k]
        for leg, joints in zip(self.legs, self.leg_joints, strict=True):
            set_chart_data(self.charts[leg], (t, *(tau[:, j] for j in joints)))
        if series.latents is not None:
            lat = series.latents[:, k]
            if self.units is None or self.units.max() >= lat.shape[1]:
                self.units = pick_units(lat, NUM_LATENT)
            set_chart_data(self.charts["latents"], (t, *(lat[:, u] for u in self.units)))


@dataclass
class PlotSeries:
    """What every page's charts draw, stacked once per panel tick for all shown worlds: eight pages cost
    one pass over the history, not eight."""

    t: np.ndarray
    """(T,) sim time [s]"""
    rewards: list[np.ndarray]
    cmd: np.ndarray
    """(T, K, 3)"""
    vel: np.ndarray
    tau: np.ndarray
    """(T, K, J)"""
    latents: np.ndarray | None
    """(T, K, H), or None while some frame has none"""

    @staticmethod
    def of(history: deque[Frame], reward_names: list[str]) -> PlotSeries | None:
        frames = list(history)
        # at most MAX_POINTS per series: a software-rendered page redraws every chart on each update
        frames = frames[:: max(1, int(np.ceil(len(frames) / MAX_POINTS)))]
        if len(frames) < 2:
            return None
        lat = [f.latents for f in frames]
        return PlotSeries(
            t=np.array([f.t for f in frames]),
            rewards=[np.array([f.rewards.get(n, 0.0) for f in frames]) for n in reward_names],
            cmd=np.stack([f.command[:, :VELOCITY_COLUMNS] for f in frames]),
            vel=np.stack([f.velocity for f in frames]),
            tau=np.stack([f.torques for f in frames]),
            latents=None if any(x is None for x in lat) else np.stack(lat),
        )


def pick_units(latents: np.ndarray, n: int) -> np.ndarray:
    """The n most active units (by variance over time), so the plot shows neurons that do something."""
    var = latents.var(axis=0)
    return np.sort(np.argsort(var)[::-1][:n])


class StatusPanel:
    """The source's status as markdown lines and a progress bar; the checkpoint list kept current."""

    def __init__(self, gui: viser.GuiApi):
        self.text = gui.add_markdown("")
        # not animated: the moving stripes restyle the page every frame (main thread 16% → 12% busy)
        self.progress = gui.add_progress_bar(0.0, animated=False)

    def update(self, status: Status, checkpoint: viser.GuiDropdownHandle | None) -> None:
        # written only when changed: each write re-renders the panel, which a software-WebGL page
        # repaints (measured: 7.3-8.1 fps with these writes at 5 Hz, 9.6 without)
        text = "  \n".join(f"**{k}** {v}" for k, v in status.fields.items())
        if self.text.content != text:
            self.text.content = text
        if self.progress.value != status.progress:
            self.progress.value = status.progress
        if (
            checkpoint is not None and status.checkpoints is not None
        ):  # new ones appear as training saves them
            opts = ("(none)", *status.checkpoints)
            if tuple(checkpoint.options) != opts:
                checkpoint.options = opts


class TsnePanel:
    """A plotly scatter of t-SNE'd latents, on every page: the source's latest snapshot."""

    def __init__(self):
        self.handles: dict[int, viser.GuiPlotlyHandle] = {}
        """per page (client id); a page that leaves is dropped, with its figure"""
        self.shown: Embedding | None = None

    def build(self, gui: viser.GuiApi, page: int) -> None:
        self.handles[page] = gui.add_plotly(self.figure(self.shown), aspect=1.0)

    def drop(self, page: int) -> None:
        self.handles.pop(page, None)

    def show(self, emb: Embedding | None) -> None:
        if emb is self.shown:
            return
        self.shown = emb
        fig = self.figure(emb)
        for page, h in list(self.handles.items()):
            try:
                h.figure = fig
            except Exception:
                self.handles.pop(page, None)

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
