"""Driving the selected world from the keyboard and from a gamepad read in the browser (static/drive.js)."""

import os

import numpy as np
import pytest
from pages import PAGE_LOAD_MS, wait_until

from leglab.app.bench.browser import CHROMIUM, FLAGS, chromium_env, number_input
from leglab.app.lab.live import Lab
from leglab.app.lab.stream_process import StreamProcess
from leglab.app.lab.viewer import free_port
from leglab.core.commands import parse_drive
from leglab.core.config import EnvCfg
from leglab.policies.ppo_cfg import PPOCfg

playwright = pytest.importorskip("playwright.sync_api")

# a gamepad the test moves: navigator.getGamepads() reads window.fakePad
FAKE_PAD = """
window.fakePad = {connected: true, id: "test pad", axes: [0, 0, 0, 0],
                  buttons: Array.from({length: 16}, () => ({pressed: false, value: 0}))};
navigator.getGamepads = () => [window.fakePad];
"""


def test_drive_messages_are_checked_and_clamped():
    assert parse_drive('{"seq": 1, "v": [2, -0.5, 0]}', 6) == {"v": [1.0, -0.5, 0.0]}
    assert parse_drive('{"seq": 2, "gait": 3}', 6) == {"gait": 3}
    for bad in ("w", '{"v": [1, 0]}', '{"v": [1, 0, "x"]}', '{"gait": 7}', '{"go": 1}', "[1]"):
        with pytest.raises(ValueError, match="drive"):
            parse_drive(bad, 6)


def test_a_held_stick_ramps_the_command_and_letting_go_brings_it_back():
    from leglab.core.env import VelocityEnv

    env = VelocityEnv(EnvCfg(num_envs=2))
    cmd = env.command
    cmd.values[:, :3] = 0.0
    cmd.drive(np.array([0]), '{"seq": 1, "v": [1, 0, 0]}', now=0.0)
    vx = []
    for _ in range(150):  # 3 s
        cmd.tick(env.dt)
        vx.append(float(cmd.cmd[0, 0]))
    assert vx[49] == pytest.approx(0.5, abs=0.02) and vx[-1] == pytest.approx(1.0)  # 0.5 m/s², to the end
    assert np.all(np.diff(vx) >= 0)
    assert cmd.held[0] and not cmd.held[1]
    cmd.release_stale(now=1.0)  # a page that still speaks keeps driving
    assert cmd.drive_target[0, 0] == 1.0
    cmd.release_stale(now=2.0)  # one that went quiet lets go
    for _ in range(49):
        cmd.tick(env.dt)
    assert 0.0 < cmd.cmd[0, 0] < 0.05  # braking is twice as quick: 1 m/s²
    cmd.tick(env.dt)
    assert cmd.cmd[0, 0] == 0.0 and not cmd.driving[0]


@pytest.fixture(scope="module")
def drive_page():
    if not os.path.exists(CHROMIUM):
        pytest.skip("Debian chromium is not installed (apt install chromium)")
    import tempfile

    with playwright.sync_playwright() as p, tempfile.TemporaryDirectory() as runs:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=FLAGS, env=chromium_env())
        lab = Lab(
            runs, train_cfg=EnvCfg(num_envs=8), num_shown=2, ppo=PPOCfg(num_steps_per_env=8), record=False
        )
        # the stream as `leglab serve` runs it, in a process of its own: keys and sticks cross to the sim
        viewer = StreamProcess(lab, port=free_port())
        lab.start()
        viewer.start()
        ctx = browser.new_context(viewport={"width": 1100, "height": 700})
        ctx.add_init_script(FAKE_PAD)
        page = ctx.new_page()
        page.goto(viewer.url)
        page.get_by_text("vx actual").wait_for(timeout=PAGE_LOAD_MS)
        page.wait_for_function("() => window.leglabDrive !== undefined", timeout=PAGE_LOAD_MS)
        page.evaluate("() => document.activeElement && document.activeElement.blur()")  # no field has focus
        try:
            yield lab, viewer, page
        finally:
            ctx.close()
            lab.shutdown()
            viewer.stop()
            browser.close()


@pytest.mark.slow
def test_holding_w_drives_the_selected_world_and_the_slider_shows_it(drive_page):
    lab, _, page = drive_page
    world, other = (int(w) for w in lab.stream.worlds[:2])
    cmd = lab.env.command
    page.keyboard.down("w")
    wait_until(lambda: cmd.cmd[world, 0] > 0.3, 20, "holding W never drove vx above 0.3")
    wait_until(
        lambda: float(number_input(page, "vx").input_value()) > 0.3, 10, "the vx slider never showed it"
    )
    page.keyboard.up("w")
    wait_until(
        lambda: cmd.cmd[world, 0] == 0.0 and not cmd.driving[world], 20, "releasing W never stopped it"
    )
    # only the selected world is driven (the other one's commands still resample: it is not held)
    assert cmd.held[world] and not cmd.held[other] and not cmd.driving[other]
    page.keyboard.down("q")  # yaw left, positive
    wait_until(lambda: cmd.cmd[world, 2] > 0.2, 20, "Q never turned it")
    page.keyboard.up("q")
    page.keyboard.press("4")  # the fourth gait of the dropdown
    wait_until(lambda: cmd.value(world, "gait") == lab.env.gait_names[3], 10, "the number key picked no gait")
    page.keyboard.press("Space")
    wait_until(lambda: lab.paused.is_set(), 10, "space did not pause")
    page.keyboard.press("Space")
    wait_until(lambda: not lab.paused.is_set(), 10, "space did not resume")


@pytest.mark.slow
def test_a_gamepad_in_the_browser_drives_and_picks_gaits(drive_page):
    lab, _, page = drive_page
    world = int(lab.stream.worlds[0])
    cmd = lab.env.command
    page.evaluate("() => { window.fakePad.axes = [-1, 0, 0, 0]; }")  # left stick hard left: +vy
    wait_until(lambda: cmd.cmd[world, 1] > 0.2, 20, "the stick never drove vy")
    page.evaluate("() => { window.fakePad.axes = [0, 0, 0, 0]; }")
    wait_until(lambda: cmd.cmd[world, 1] == 0.0, 20, "the stick's release never stopped it")
    page.evaluate("() => { window.fakePad.buttons[1].pressed = true; }")  # B: the second gait
    wait_until(lambda: cmd.value(world, "gait") == lab.env.gait_names[1], 10, "button B picked no gait")
    page.evaluate("() => { window.fakePad.buttons[1].pressed = false; }")
