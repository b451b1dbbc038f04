"""A page's GUI, built when it connects: the source's controls as widgets, the token field of a lab that
needs one, the page's own world selector and camera follow, its plots and t-SNE panel. Widgets only queue
changes (`Viewer.send`); the sim thread applies them."""

from __future__ import annotations

import time
from dataclasses import replace
from typing import TYPE_CHECKING

from ...core.commands import Control
from .clients import DRIVE_HINT, ClientState, drive_script_html
from .panels import Plots, StatusPanel
from .source import clamped
from .terrain_view import curriculum_figure

if TYPE_CHECKING:
    from .viewer import Viewer


def build_page(viewer: Viewer, st: ClientState) -> None:
    """A new page's GUI: the source's controls by folder, its access and view controls, plots, t-SNE."""
    gui, h = st.client.gui, st.handles
    controls = viewer.source.controls()
    folders = list(dict.fromkeys(c.folder for c in controls))
    first, rest = folders[0], [f for f in folders[1:] if f not in ("Training", "t-SNE")]
    for name in (first, *rest, "Training"):
        with gui.add_folder(name):
            if name == first:
                add_access_controls(viewer, st)
            if name == "Training":
                st.status = StatusPanel(gui)
                if getattr(viewer.source, "curriculum", lambda: None)() is not None:
                    st.curriculum = gui.add_plotly(curriculum_figure({}, [], []), aspect=1.0)
            for ctl in controls:
                if ctl.folder == name:
                    h[ctl.label] = add_control(viewer, st, ctl)
                    st.controls.append((ctl, h[ctl.label]))
            if name == first:
                add_view_controls(viewer, st)
    latent_title = getattr(viewer.source, "latent_title", None)  # a recording's source has none
    st.plots = Plots(
        gui, viewer.source.reward_names, viewer.source.robot, *([latent_title] if latent_title else [])
    )
    with gui.add_folder("t-SNE"):
        for ctl in controls:
            if ctl.folder == "t-SNE":
                h[ctl.label] = add_control(viewer, st, ctl)
                st.controls.append((ctl, h[ctl.label]))
        viewer.tsne.build(gui, st.client.client_id)


def add_access_controls(viewer: Viewer, st: ClientState) -> None:
    """A `token` field when changes need one; a line saying so when the lab is view-only."""
    gui = st.client.gui
    if viewer.access.view_only:
        gui.add_text("access", "view only", disabled=True)
    elif viewer.access.token is not None:
        box = gui.add_text("token", "")

        @box.on_update
        def _(event) -> None:
            if event.client is None or st.allowed:
                return
            if viewer.access.accepts(box.value):
                st.allowed = True
                for ctl, handle in st.controls:
                    handle.disabled = ctl.disabled
                st.client.add_notification(
                    "token accepted", "this page may now change the lab", color="green"
                )
            else:
                st.client.add_notification("wrong token", "this page can watch only", color="red")


def add_control(viewer: Viewer, st: ClientState, ctl: Control):
    """The widget of one control on this page; a page's edit of it goes to `viewer.send`."""
    gui = st.client.gui
    if not st.allowed and ctl.kind != "scope":
        ctl = replace(ctl, disabled=True)  # greyed until the page is let in; the server checks anyway
    if ctl.kind == "slider":
        handle = gui.add_slider(
            ctl.label, ctl.low, ctl.high, ctl.step, float(ctl.default), disabled=ctl.disabled
        )
    elif ctl.kind == "dropdown":
        handle = gui.add_dropdown(
            ctl.label, ctl.options, initial_value=str(ctl.default), disabled=ctl.disabled
        )
    elif ctl.kind in ("checkbox", "scope"):
        handle = gui.add_checkbox(ctl.label, bool(ctl.default), disabled=ctl.disabled)
    elif ctl.kind == "button":
        handle = gui.add_button(ctl.label, disabled=ctl.disabled)
        handle.on_click(lambda event: viewer.send(st, ctl, True))
        return handle
    elif ctl.kind == "number":
        return gui.add_number(ctl.label, 0.0, step=ctl.step, disabled=True)
    elif ctl.kind == "text":
        return gui.add_text(ctl.label, "", disabled=True)
    elif ctl.kind == "drive":
        handle = gui.add_text(ctl.label, "", hint=DRIVE_HINT)
        gui.add_markdown(DRIVE_HINT)
        gui.add_html(drive_script_html())
    else:
        raise ValueError(f"unknown control kind {ctl.kind!r}")

    def on_update(event) -> None:
        # our own writes (a refresh, a new option list) carry no client: only a page's change is sent
        if event.client is None and (ctl.refreshed or ctl.kind == "dropdown"):
            return
        if ctl.kind == "scope":
            st.all_worlds = bool(handle.value)
            return
        if ctl.refreshed:
            st.last_user_change = time.perf_counter()
        viewer.send(st, ctl, handle.value)

    handle.on_update(on_update)
    return handle


def add_view_controls(viewer: Viewer, st: ClientState) -> None:
    """This page's `world` selector and `camera follow` toggle."""
    gui, h = st.client.gui, st.handles
    h["world"] = gui.add_slider(
        "world", 0, max(viewer.num_shown - 1, 1), 1, 0, disabled=viewer.num_shown <= 1
    )
    h["camera follow"] = gui.add_checkbox("camera follow", True)

    @h["world"].on_update
    def _(_):
        st.world = round(clamped(h["world"].value, 0, viewer.num_shown - 1, st.world))
        st.synced.clear()  # the next panel tick shows the newly selected world's values
        st.last_user_change = 0.0

    @h["camera follow"].on_update
    def _(_):
        st.follow = bool(h["camera follow"].value)
