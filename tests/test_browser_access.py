"""Who may steer the lab: the page's token and a view-only lab, in a real headless chromium."""

import contextlib
import time

import pytest
from pages import PAGE_LOAD_MS

from leglab.app.bench.browser import control_row, number_input, steer_first
from leglab.app.lab.access import Access
from leglab.app.lab.live import Lab
from leglab.app.lab.viewer import Viewer, free_port
from leglab.core.config import EnvCfg
from leglab.policies.ppo_cfg import PPOCfg

pytestmark = pytest.mark.slow
playwright = pytest.importorskip("playwright.sync_api")


@contextlib.contextmanager
def small_lab_page(browser, tmp_path, access):
    """A small training lab under `access`, and a page open on it."""
    lab = Lab(
        tmp_path, train_cfg=EnvCfg(num_envs=8), num_shown=2, ppo=PPOCfg(num_steps_per_env=8), record=False
    )
    viewer = Viewer(lab, port=free_port(), access=access)
    lab.start()
    viewer.start()
    ctx = browser.new_context(viewport={"width": 1100, "height": 700})
    try:
        page = ctx.new_page()
        page.goto(viewer.url)
        page.get_by_text("vx actual").wait_for(timeout=PAGE_LOAD_MS)
        yield lab, viewer, page
    finally:
        ctx.close()
        lab.shutdown()
        viewer.stop()


def greyed(page, label: str) -> bool:
    return control_row(page, label).locator("[role=slider]").first.get_attribute("aria-disabled") == "true"


def test_a_page_without_the_token_watches_and_typing_it_lets_the_page_steer(browser, tmp_path):
    with small_lab_page(browser, tmp_path, Access(token="open-sesame")) as (lab, viewer, page):
        box = number_input(page, "vx")
        assert greyed(page, "vx"), "a page without the token sees greyed controls"
        world = int(lab.stream.worlds[0])
        # viser leaves a disabled slider's number box editable: what is typed there reaches the server,
        # which refuses it, so it never reaches the sim
        box.fill("0.4")
        box.press("Enter")
        deadline = time.time() + 10
        while viewer.refused < 1:
            assert time.time() < deadline, "the page's change was not seen by the server"
            time.sleep(0.05)
        time.sleep(0.5)
        assert abs(float(lab.env.command.cmd[world, 0]) - 0.4) > 1e-6 and not lab.env.command.held[world]
        token = control_row(page, "token").locator("input").last
        token.fill("wrong")
        token.press("Enter")
        time.sleep(1.0)
        assert greyed(page, "vx")
        token.fill("open-sesame")
        token.press("Enter")
        deadline = time.time() + 20
        while greyed(page, "vx"):
            assert time.time() < deadline, "the token never enabled the controls"
            time.sleep(0.1)
        steer_first(box, lab, world, 0.3)  # now it reaches the sim


def test_a_view_only_lab_says_so_and_its_controls_are_greyed(browser, tmp_path):
    with small_lab_page(browser, tmp_path, Access(view_only=True)) as (_, _, page):
        assert control_row(page, "access").locator("input").last.input_value() == "view only"
        for label in ("vx", "speed"):
            assert greyed(page, label), label
        assert not greyed(page, "world"), "choosing what to watch stays the page's own"
