"""The live lab in a real headless chromium (Debian's), driven by playwright."""

import time

import imageio.v3 as iio
import numpy as np
import pytest
from pages import PAGE_LOAD_MS

from leglab.app.bench.browser import (
    CHROMIUM,
    FPS_JS,
    RENDERER_JS,
    chromium_env,
    chromium_flags,
    control_row,
    number_input,
    steer_first,
    timed_vx_change,
)
from leglab.app.lab.live import Lab
from leglab.app.lab.viewer import Viewer, free_port
from leglab.core.config import EnvCfg
from leglab.policies.ppo_cfg import PPOCfg

pytestmark = pytest.mark.slow
playwright = pytest.importorskip("playwright.sync_api")
LABELS = [
    "Pause",
    "Step",
    "Reset",
    "speed",
    "world",
    "vx",
    "vy",
    "yaw rate",
    "period",
    "amplitude",
    "gait",
    "apply to all",
    "vx actual",
    "save checkpoint",
    "checkpoint",
    "camera follow",
]


@pytest.fixture(scope="module")
def lab_page(browser, tmp_path_factory):
    runs = tmp_path_factory.mktemp("runs")
    lab = Lab(runs, train_cfg=EnvCfg(num_envs=32), num_shown=4, ppo=PPOCfg(num_steps_per_env=24))
    viewer = Viewer(lab, port=free_port())
    lab.start()
    viewer.start()
    ctx = browser.new_context(viewport={"width": 1280, "height": 800})
    page = ctx.new_page()
    page.goto(viewer.url)
    page.wait_for_selector("canvas", timeout=PAGE_LOAD_MS)
    page.get_by_text("vx actual").wait_for(timeout=PAGE_LOAD_MS)
    yield lab, viewer, page
    ctx.close()
    lab.shutdown()
    viewer.stop()


def browser_of(page):
    return page.context.browser


def test_page_shows_webgl_canvas_and_every_label(lab_page):
    _, _, page = lab_page
    assert page.locator("canvas").count() >= 1
    gl = page.evaluate(
        "() => !!document.querySelector('canvas').getContext('webgl2')"
        " || !!document.querySelector('canvas').getContext('webgl')"
    )
    assert gl
    text = page.inner_text("body")
    missing = [lab for lab in LABELS if lab not in text]
    assert not missing, f"labels missing from the page: {missing}"


def test_vx_slider_changes_the_selected_worlds_command(lab_page, capsys):
    lab, viewer, page = lab_page
    box = number_input(page, "vx")
    world = int(lab.stream.worlds[0])
    steer_first(box, lab, world)  # held from here on: no resample refreshes the box under the typing
    timed = [
        timed_vx_change(box, lab, world, v) for v in (0.8, -0.6, 0.3, 0.9, -0.2, 0.45, 0.7, -0.9, 0.1, 0.6)
    ]
    latencies, queued, seen = np.array(timed).T
    assert lab.env.command.cmd[world, 0] == pytest.approx(0.6)
    p95 = float(np.percentile(latencies, 95))
    with capsys.disabled():
        print(
            f"\nvx slider → sim command latency: median {1e3 * np.median(latencies):.0f} ms, p95 {1e3 * p95:.0f} ms"
            f" (in the lab's queue: p95 {1e3 * np.percentile(queued, 95):.0f} ms; seen by the test's polling"
            f" thread: p95 {1e3 * np.percentile(seen, 95):.0f} ms)"
        )
    # timing is reported, not enforced, here (a loaded CI machine); this bound only catches a stalled queue
    assert p95 < 2.0
    other = int(lab.stream.worlds[1])
    assert abs(float(lab.env.command.cmd[other, 0]) - 0.6) > 1e-6, (
        "apply to all is off: other worlds keep theirs"
    )


def test_gait_dropdown_switches_the_selected_worlds_gait(lab_page):
    lab, _, page = lab_page
    world = int(lab.stream.worlds[0])
    control_row(page, "gait").locator("input:not([type=hidden])").first.click()
    page.get_by_role("option", name="pace", exact=True).click()
    deadline = time.time() + 10
    while lab.env.command.value(world, "gait") != "pace":
        assert time.time() < deadline, "the gait never reached the sim"
        time.sleep(0.01)
    # the sim follows it: that world's feedforward now lifts its two left feet together
    offsets = lab.env.gait_offsets[lab.env.command.gait_idx[world]]
    assert offsets[0] == offsets[2] and offsets[1] == offsets[3] and offsets[0] != offsets[1]


def test_out_of_range_value_from_a_page_is_clamped_on_the_server(lab_page):
    lab, _, _ = lab_page
    from leglab.app.lab.source import Change

    got = []
    lab.queue.put(Change("vx", 7.5, np.array([0]), got.append))
    lab.queue.put(Change("amplitude", -3.0, np.array([0]), got.append))
    lab.queue.put(Change("vx", float("nan"), np.array([0]), got.append))
    deadline = time.time() + 5
    while len(got) < 3 and time.time() < deadline:
        time.sleep(0.01)
    assert got[0] == 1.0 and got[1] == 0.5 and isinstance(got[2], ValueError)
    assert float(lab.env.command.cmd[0, 0]) == 1.0


def test_hostile_playback_values_are_clamped_and_non_numbers_ignored(lab_page):
    # viser runs a control's callback when its value is set server-side, so these drive the real callbacks
    lab, viewer, _ = lab_page
    st = next(iter(viewer.clients.values()))
    speed, world = st.handles["speed"], st.handles["world"]
    try:
        for bad in (float("nan"), float("inf"), 100.0):
            speed.value = bad
        assert lab.speed == 4.0  # nan kept the old speed; inf and 100 clamp to the top
        speed.value = float("nan")
        assert lab.speed == 4.0
        world.value = 10**9  # an int slider: viser itself refuses a NaN for it
        assert st.world == viewer.num_shown - 1
    finally:
        speed.value, world.value = 1.0, 0
    assert lab.speed == 1.0 and st.world == 0


def test_screenshot_is_not_blank_and_robots_move(lab_page, tmp_path):
    _, viewer, page = lab_page
    time.sleep(2)
    a = iio.imread(page.screenshot())
    assert a.std() > 5.0
    n0 = viewer.frames_shown
    deadline = time.time() + 20
    while viewer.frames_shown <= n0 + 5:
        assert time.time() < deadline, "the frame stream stalled"
        time.sleep(0.1)


def test_second_tab_picks_its_own_world_and_leaving_breaks_nothing(lab_page):
    lab, viewer, page = lab_page
    ctx = browser_of(page).new_context(viewport={"width": 1100, "height": 700})
    other = ctx.new_page()
    other.goto(viewer.url)
    other.get_by_text("vx actual").wait_for(timeout=PAGE_LOAD_MS)
    box = number_input(other, "world")
    box.fill("2")
    box.press("Enter")
    deadline = time.time() + 10
    while sorted(st.world for st in viewer.clients.values()) != [0, 2]:
        assert time.time() < deadline, "each page keeps its own selected world"
        time.sleep(0.05)
    ctx.close()  # leaves mid-stream
    deadline = time.time() + 10
    while len(viewer.clients) != 1:
        assert time.time() < deadline
        time.sleep(0.05)
    n0, it0 = viewer.frames_shown, lab.stream.step
    deadline = time.time() + 20  # chromium's software WebGL shares the two cores, so allow time
    while not (viewer.frames_shown > n0 + 3 and lab.stream.step > it0 + 3):
        assert time.time() < deadline, "stream and training go on"
        time.sleep(0.1)
    assert viewer.thread.is_alive()


def test_page_frame_rate(lab_page, capsys):
    _, _, page = lab_page
    fps = page.evaluate(FPS_JS, 3000)
    with capsys.disabled():
        print(f"\npage frame rate with 4 robots, llvmpipe software WebGL, training alongside: {fps:.1f} fps")
    # the figure is reported, not enforced: on two cores chromium's software WebGL shares the CPU with the
    # sim; this bound only catches a page that stopped rendering
    assert fps >= 0.3


@pytest.fixture(scope="module")
def replay_page(browser, lab_page, tmp_path_factory):
    from leglab.app.cli import main
    from leglab.app.lab.replay import ReplaySource
    from leglab.core.recording import read_recording

    lab, _, _ = lab_page
    lab.paused.set()  # the live lab's training would only slow this module's replay down
    d = tmp_path_factory.mktemp("replay") / "run"
    assert main(["train", "--num-envs", "16", "--iterations", "4", "--run-dir", str(d)]) == 0
    source = ReplaySource(read_recording(d / "session.rrd"))
    viewer = Viewer(source, port=free_port())
    source.start()
    viewer.start()
    ctx = browser.new_context(viewport={"width": 1280, "height": 800})
    page = ctx.new_page()
    page.goto(viewer.url)
    page.get_by_text("Recorded commands").wait_for(timeout=PAGE_LOAD_MS)
    yield viewer, page, d
    ctx.close()
    viewer.stop()
    source.shutdown()


def test_replay_timeline_slider_moves_the_robot(replay_page):
    viewer, page, _ = replay_page
    page.locator("label", has_text="Pause").first.click()  # pause, then seek by hand
    deadline = time.time() + 10
    while not viewer.source.paused.is_set():
        assert time.time() < deadline
        time.sleep(0.05)
    text = page.inner_text("body")
    assert "time" in text and "speed" in text and "vx actual" in text
    # the box shows the frame the replay stopped on (it showed the last panel tick's time, up to 0.2 s
    # before; typing that stale value changed nothing, so the page sent no seek)
    box, deadline = number_input(page, "time"), time.time() + 10
    while abs(float(box.input_value() or "nan") - round(viewer.source.t, 2)) > 1e-6:
        assert time.time() < deadline, f"paused at {viewer.source.t:.2f} s, the box shows {box.input_value()}"
        time.sleep(0.05)
    positions = []
    for t in (0.1, 1.5):
        box = number_input(page, "time")
        box.fill(str(t))
        box.press("Enter")
        deadline = time.time() + 10
        while abs(viewer.source.t - t) > 0.05:
            assert time.time() < deadline, f"seek to {t} s never reached the replay"
            time.sleep(0.05)
        time.sleep(0.5)
        positions.append(viewer.history[-1].qpos[0, :3].copy())
    assert np.linalg.norm(positions[1] - positions[0]) > 0.01, "seeking moved the robot"


TSNE_LEGEND_JS = "() => Array.from(document.querySelectorAll('.js-plotly-plot g.legend text.legendtext')).map(e => e.textContent)"


def test_replay_shows_the_gaits_contacts_and_tsne_the_live_session_showed(browser, lab_page):
    # one viewer code path: the live lab and a replay of its own recording drive the same viewer
    from leglab.app.lab.replay import ReplaySource
    from leglab.app.lab.source import Change
    from leglab.core.recording import read_recording

    lab, live_viewer, live_page = lab_page
    was_paused = lab.paused.is_set()
    lab.paused.clear()
    world = int(lab.worlds[0])
    lab.queue.put(Change("gait", "bound", np.array([world])))
    deadline = time.time() + 30
    while lab.env.command.value(world, "gait") != "bound" or lab.tsne.last is None:
        assert time.time() < deadline, "the gait change or the t-SNE never happened"
        if lab.tsne.last is None:
            lab.apply(Change("refresh t-SNE", True))
        time.sleep(0.5)
    while not live_page.evaluate(TSNE_LEGEND_JS):
        assert time.time() < deadline, "the live page never drew the t-SNE"
        time.sleep(0.2)
    live_legend = sorted(live_page.evaluate(TSNE_LEGEND_JS))
    time.sleep(1.0)  # frames with the new gait
    lab.recorder.flush()
    if was_paused:
        lab.paused.set()
    live = list(live_viewer.history)[-1]

    source = ReplaySource(read_recording(lab.recorder.path))
    viewer = Viewer(source, port=free_port())
    source.paused.set()
    source.seek(source.duration)  # the end of the recording: after the gait change and the snapshot
    source.start()
    viewer.start()
    ctx = browser.new_context(viewport={"width": 1280, "height": 800})
    page = ctx.new_page()
    try:
        page.goto(viewer.url)
        page.get_by_text("Recorded commands").wait_for(timeout=PAGE_LOAD_MS)
        deadline = time.time() + 30
        while not (viewer.history and page.evaluate(TSNE_LEGEND_JS)):
            assert time.time() < deadline, "the replay page never drew its frame and t-SNE"
            time.sleep(0.2)
        shown = viewer.history[-1]
        assert shown.gait[0] == "bound" and shown.gait[1:] == live.gait[1:]
        assert shown.contacts.shape == live.contacts.shape and shown.contacts.any(), "contacts replay"
        gait_box = control_row(page, "gait").locator("input").first
        while gait_box.input_value() != "bound":
            assert time.time() < deadline, f"the replay page shows gait {gait_box.input_value()!r}"
            time.sleep(0.2)
        assert sorted(page.evaluate(TSNE_LEGEND_JS)) == live_legend
    finally:
        ctx.close()
        viewer.stop()
        source.shutdown()


def test_exported_html_opens_offline_and_draws(replay_page, tmp_path):
    from leglab.app.cli import main

    _, page, run = replay_page
    out = tmp_path / "page.html"
    assert main(["export-html", str(run / "session.rrd"), "--out", str(out)]) == 0
    ctx = browser_of(page).new_context(offline=True)
    p = ctx.new_page()
    errors = []
    p.on("pageerror", lambda e: errors.append(str(e)))
    p.goto(out.as_uri())
    p.wait_for_selector("canvas", timeout=PAGE_LOAD_MS)
    time.sleep(3)
    shot = iio.imread(p.screenshot())
    ctx.close()
    assert not errors, errors
    assert shot.std() > 5.0


def test_bad_checkpoint_choices_are_refused_and_the_running_policy_stays(lab_page):
    from leglab.app.lab.source import Change
    from leglab.policies.checkpoints import CheckpointError

    lab, _, _ = lab_page
    bad = lab.runs_root / "broken"
    bad.mkdir(exist_ok=True)
    (bad / "config.json").write_text((lab.run_dir / "config.json").read_text())
    (bad / "model_3.pt").write_bytes(b"garbage")
    assert "broken/model_3.pt" in lab.checkpoints()
    got = []
    for choice in ("../../etc/passwd", "/etc/hostname", "broken/model_3.pt"):
        lab.queue.put(Change("checkpoint", choice, reply=got.append))
    was_paused = lab.paused.is_set()
    lab.paused.clear()
    deadline = time.time() + 30
    while len(got) < 3 and time.time() < deadline:
        time.sleep(0.05)
    if was_paused:
        lab.paused.set()
    assert len(got) == 3 and all(isinstance(r, CheckpointError) for r in got), got
    assert "not a checkpoint under" in str(got[0]) and "corrupt" in str(got[2])
    assert lab.mode == "train" and lab.policy is None and not lab.trainer.stop_requested


def test_pages_draw_with_mesa_llvmpipe(browser):
    # the figures this suite and `bench --browser` report are llvmpipe's: .ci/run installs libegl1 and
    # libgl1-mesa-dri, and chromium silently falls back to SwiftShader (1.5-2.5x slower here) without them
    page = browser.new_page()
    renderer = page.evaluate(RENDERER_JS)
    page.close()
    assert "llvmpipe" in renderer, renderer


def test_no_msaa_switch_drops_the_multisampling_a_page_asks_for(browser):
    # `leglab bench --browser --no-msaa` claims to measure the page without 4x MSAA; check that chromium obeys
    ask = "() => { const g = document.createElement('canvas').getContext('webgl2', {antialias: true}); return g.getParameter(g.SAMPLES); }"
    page = browser.new_page()
    assert page.evaluate(ask) == 4
    page.close()
    b = browser.browser_type.launch(
        executable_path=CHROMIUM, args=chromium_flags(msaa=False), env=chromium_env()
    )
    try:
        assert b.new_page().evaluate(ask) == 0
    finally:
        b.close()
