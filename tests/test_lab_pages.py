"""The lab's pages, second round: eight at once, a page told what the lab does before its first frame, and
plots whose time axes are seconds of sim time."""

import contextlib
import re
import tempfile
import time

import numpy as np
import pytest
from pages import PAGE_LOAD_MS, pages_on_their_own_worlds, wait_until

from leglab.app.bench.client import PageClient
from leglab.app.lab.live import Lab
from leglab.app.lab.viewer import Viewer, free_port
from leglab.core.config import EnvCfg
from leglab.policies.ppo_cfg import PPOCfg

pytestmark = pytest.mark.slow
pytest.importorskip("playwright.sync_api")

# every string the page's 2D canvases draw (uPlot draws its axis values with fillText)
RECORD_TEXT = """
window.drawnText = [];
const fill = CanvasRenderingContext2D.prototype.fillText;
CanvasRenderingContext2D.prototype.fillText = function (text, ...rest) {
  window.drawnText.push(String(text));
  return fill.call(this, text, ...rest);
};
"""


def small_lab(tmp: str, envs: int = 8) -> tuple[Lab, Viewer]:
    lab = Lab(
        tmp, train_cfg=EnvCfg(num_envs=envs), num_shown=8, ppo=PPOCfg(num_steps_per_env=8), record=False
    )
    return lab, Viewer(lab, port=free_port())


def test_eight_pages_each_get_frames_and_their_own_world_and_leaving_together_breaks_nothing(tmp_path):
    lab, viewer = small_lab(str(tmp_path), envs=16)
    lab.start()
    viewer.start()
    try:
        pages = pages_on_their_own_worlds(viewer, 8)
        wait_until(
            lambda: sorted(st.world for st in viewer.clients.values()) == list(range(8)), 30, "own worlds"
        )
        # each page's own controls: page 3 steers its world, nobody else's
        world3 = int(lab.stream.worlds[3])
        pages[3].set_value("vx", 0.35)
        # the value and the held mark are two writes on the sim thread: wait for both before reading the rest
        cmd = lab.env.command
        wait_until(lambda: abs(cmd.cmd[world3, 0] - 0.35) < 1e-6 and cmd.held[world3], 20, "page 3's vx")
        assert [bool(cmd.held[int(w)]) for w in lab.stream.worlds[:8]] == [i == 3 for i in range(8)]
        for page in pages:  # all at once
            page.close()
        wait_until(lambda: not viewer.clients, 20, "every page dropped")
        n0, step0 = viewer.frames_shown, lab.stream.step
        wait_until(
            lambda: lab.stream.step > step0 + 10 and viewer.frames_shown > n0 + 3, 30, "training goes on"
        )
        assert viewer.thread.is_alive() and lab.thread.is_alive() and viewer.errors == 0, viewer.last_error
    finally:
        lab.shutdown()
        viewer.stop()


@contextlib.contextmanager
def page_on_lab(browser, init_script: str | None = None, start: bool = True, height: int = 700):
    """A small training lab (its sim thread started unless `start` is False) and a page open on it."""
    with tempfile.TemporaryDirectory() as tmp:
        lab, viewer = small_lab(tmp)
        if start:
            lab.start()
        viewer.start()
        ctx = browser.new_context(viewport={"width": 1100, "height": height})
        if init_script:
            ctx.add_init_script(init_script)
        page = ctx.new_page()
        try:
            page.goto(viewer.url)
            yield lab, viewer, page
        finally:
            ctx.close()
            lab.shutdown()
            viewer.stop()


def test_a_page_hears_what_the_lab_is_doing_before_its_first_frame(browser):
    with page_on_lab(browser, start=False) as (lab, viewer, page):  # no frame exists yet
        notice = page.get_by_text("leglab is starting this page")
        notice.wait_for(timeout=PAGE_LOAD_MS)
        assert "training" in page.inner_text("body") and "robots appear" in page.inner_text("body")
        lab.start()
        notice.wait_for(state="detached", timeout=30_000)
        assert viewer.frames_shown > 0


def test_plot_time_axes_print_seconds_not_dates(browser):
    with page_on_lab(browser, RECORD_TEXT, height=900) as (lab, _, page):
        page.get_by_text("vx actual").wait_for(timeout=PAGE_LOAD_MS)
        page.get_by_text("Plots", exact=True).click()  # the folder starts closed
        page.get_by_text("commanded vs actual").wait_for(timeout=30_000)
        wait_until(lambda: lab.stream.step * lab.env.dt > 3.0, 60, "three seconds of sim time")
        page.evaluate("() => { window.drawnText = []; }")
        time.sleep(3.0)
        drawn = page.evaluate("() => window.drawnText")
        assert "sim time [s]" in drawn
        dates = [t for t in drawn if re.search(r"\d+/\d+/\d+|[ap]m$|^:\d", t)]
        assert not dates, f"date-like axis labels: {dates[:5]}"
        numbers = [float(t) for t in drawn if re.fullmatch(r"-?\d+(\.\d+)?", t)]
        assert numbers and max(numbers) >= 2.0, drawn[:40]  # seconds of sim time, not 1/1/70


def test_a_page_s_camera_follows_its_world_at_the_lab_s_offset(browser):
    with page_on_lab(browser) as (_, viewer, page):
        page.get_by_text("vx actual").wait_for(timeout=PAGE_LOAD_MS)
        wait_until(lambda: len(viewer.clients) == 1, 30, "the page registered")
        st = next(iter(viewer.clients.values()))

        def target_gap() -> float:
            # what the page reports looking at, against the followed trunk (display offsets included)
            base = viewer.kin(viewer.history[-1].qpos)[0][st.world, 1]
            return float(np.linalg.norm(np.asarray(st.client.camera.look_at) - base))

        # the page's report trails the robot on a loaded machine: near it, not 1.9 m off at the origin
        gaps = []
        wait_until(
            lambda: gaps.append(target_gap()) or gaps[-1] < 0.4, 60, f"camera never followed: {gaps[-5:]}"
        )
        offset = np.asarray(st.client.camera.position) - np.asarray(st.client.camera.look_at)
        assert np.allclose(offset, [-1.0, -1.4, 0.7], atol=0.2), offset


def test_eight_pages_over_a_tight_cpu_budget_get_fewer_frames_and_training_keeps_going(tmp_path):
    """The stream measures its own CPU (our thread and viser's loop): eight pages on a budget far below what
    they cost bring the rate to its floor, every page still gets frames, and with no budget they get them faster."""
    from leglab.app.lab.viewer import MIN_RATE

    lab, _ = small_lab(str(tmp_path), envs=16)
    lab.start()
    try:
        fps = {}
        for share in (1e-4, 1.0):
            viewer = Viewer(lab, port=free_port(), cpu_share=share)
            viewer.start()
            pages = [PageClient(viewer.url) for _ in range(8)]
            try:
                wait_until(lambda v=viewer: len(v.clients) == 8, 60, "eight pages registered")
                time.sleep(5.0)  # the rate settles within a few of its one-second windows
                counts, f0, t0 = [p.frames for p in pages], viewer.frames_shown, time.perf_counter()
                time.sleep(4.0)
                fps[share] = (viewer.frames_shown - f0) / (time.perf_counter() - t0)
                assert all(p.frames > c for p, c in zip(pages, counts, strict=True))
                assert viewer.cpu_used > 0.0 and viewer.errors == 0, viewer.last_error
            finally:
                for page in pages:
                    page.close()
                viewer.stop()
        assert MIN_RATE * 0.5 < fps[1e-4] < MIN_RATE * 1.6, fps
        assert fps[1.0] > 1.5 * fps[1e-4], fps  # unbounded, the same pages get frames faster
        assert lab.thread.is_alive()
    finally:
        lab.shutdown()
