"""The viewer without a browser: refreshed controls come from frames, a page's changes go to the source."""

import time
from types import SimpleNamespace

import numpy as np
import pytest

from leglab.app.lab.clients import ClientState
from leglab.app.lab.live import Lab
from leglab.app.lab.page import add_control
from leglab.app.lab.source import Change, clamped
from leglab.app.lab.viewer import Viewer, free_port
from leglab.core.commands import COMMAND_LABELS
from leglab.core.config import EnvCfg


@pytest.fixture
def viewer(tmp_path):
    lab = Lab(tmp_path, train_cfg=EnvCfg(num_envs=4), num_shown=2, record=False)
    v = Viewer(lab, port=free_port())
    yield v
    v.stop()
    lab.shutdown()


def test_refresh_comes_from_the_frame_and_leaves_a_users_edit_in_flight(viewer):
    # viser sets a control's value before it calls our callback; a refresh in that window used to write
    # the sim's old value back, and the user's change was lost
    lab = viewer.source
    frames = []
    lab.stream.add_sink(frames.append)
    lab.env.step(lab.trainer.runner.alg.actor(lab.env.get_observations()).detach())
    st = ClientState(client=None)
    st.handles = {label: SimpleNamespace(value=None) for label in (*COMMAND_LABELS, "gait", "vx actual")}
    values = lab.control_values(frames[-1], 0)
    for label, v in values.items():
        st.refresh(label, v)
    world = int(lab.worlds[0])
    assert st.handles["vx"].value == pytest.approx(lab.env.command.value(world, "vx"), abs=1e-4)
    assert st.handles["gait"].value == lab.env.command.value(world, "gait")
    assert st.handles["vx actual"].value == pytest.approx(float(lab.env.base_lin_vel[world, 0]), abs=1e-3)

    st.handles["vx"].value = 0.77  # the page's edit, not yet queued
    for label, v in lab.control_values(frames[-1], 0).items():
        st.refresh(label, v)
    assert st.handles["vx"].value == 0.77

    lab.env.command.apply([world], "vx", 0.3)  # the sim's value moves (a resample, a change applied)
    lab.env.command.apply([world], "gait", "pace")
    lab.env.step(lab.trainer.runner.alg.actor(lab.env.get_observations()).detach())
    for label, v in lab.control_values(frames[-1], 0).items():
        st.refresh(label, v)
    assert st.handles["vx"].value == pytest.approx(0.3) and st.handles["gait"].value == "pace"


def test_a_pages_change_reaches_the_source_and_the_servers_own_writes_do_not(viewer):
    lab = viewer.source
    # the controls built on the server's shared GUI: the same handles and callbacks a page's GUI gets
    st = ClientState(client=SimpleNamespace(gui=viewer.server.gui, add_notification=lambda *a, **k: None))
    controls = {c.label: c for c in lab.controls()}
    vx, speed = (add_control(viewer, st, controls[label]) for label in ("vx", "speed"))
    st.handles["vx"] = vx
    page = SimpleNamespace(client=object())  # an event from a page carries its client

    st.refresh("vx", 0.9)  # a refresh: its callback carries no client, so no change is queued
    assert vx.value == 0.9 and lab.queue.empty()
    vx._impl.value = 0.4  # the page's edit, as viser applies it before our callback runs
    vx._impl.update_cb[0](page)
    ch = lab.queue.get_nowait()
    assert ch.label == "vx" and ch.value == 0.4 and list(ch.worlds) == [int(lab.worlds[0])]
    st.all_worlds = True  # the page's "apply to all": every world
    vx._impl.update_cb[0](page)
    assert lab.queue.get_nowait().worlds is None

    speed.value = 2.5  # a playback control acts at once, and a value that is not a number is ignored
    assert lab.speed == 2.5
    speed.value = float("nan")
    assert lab.speed == 2.5


def test_a_change_queued_in_the_ppo_update_lands_before_the_next_env_step(tmp_path):
    # the update runs no env steps for a few hundred ms; a change queued at its last optimizer step used to
    # wait for the next rollout
    lab = Lab(tmp_path, train_cfg=EnvCfg(num_envs=8), num_shown=2, record=False, train_iterations=1)
    alg, ppo = lab.trainer.runner.alg, lab.trainer.ppo
    steps = {"env": 0, "opt": 0}
    lab.env.step_listeners.insert(0, lambda env: steps.__setitem__("env", steps["env"] + 1))
    seen: dict = {}

    def queue_at_last_step(opt, args, kwargs):  # a pre-hook: the lab's post-hook runs after it
        steps["opt"] += 1
        if steps["opt"] == ppo.num_learning_epochs * ppo.num_mini_batches:
            seen["queued"] = steps["env"]
            reply = lambda applied: seen.update(applied=applied, at=steps["env"])  # noqa: E731
            lab.queue.put(Change("vx", 0.42, np.array([0]), reply))

    alg.optimizer.register_step_pre_hook(queue_at_last_step)
    lab.start()
    deadline = time.monotonic() + 120
    while "applied" not in seen and time.monotonic() < deadline:
        time.sleep(0.05)
    lab.shutdown()
    assert seen["applied"] == pytest.approx(0.42)
    assert seen["at"] == seen["queued"], "the change waited for an env step"
    assert lab.env.command.cmd[0, 0] == pytest.approx(0.42)


def test_trails_show_each_worlds_base_path_and_its_foot_positions(viewer):
    frames = []
    viewer.source.stream.add_sink(frames.append)
    viewer.source.start()
    deadline = time.monotonic() + 60
    while len(frames) < 30 and time.monotonic() < deadline:
        time.sleep(0.05)
    viewer.source.paused.set()
    frames = frames[:30]
    panel = [i % 6 == 0 or i == len(frames) - 1 for i in range(len(frames))]  # the last one redraws
    for f, plots in zip(frames, panel, strict=True):
        viewer.show(f, plots=plots)
    k = viewer.num_shown
    dots = viewer.foot_handle.points.reshape(len(frames), k, 4, 3)
    np.testing.assert_allclose(dots[-1], viewer.kin(frames[-1].qpos)[3], atol=1e-3)  # float16 on the wire
    segments = viewer.trail_handle.points
    assert segments.shape == (k * (len(viewer.trails) - 1), 2, 3)
    base = viewer.kin(frames[-1].qpos)[0][:, 1]
    np.testing.assert_allclose(segments[-k:, 1], base, atol=1e-3)


@pytest.mark.parametrize(
    "value, expected",
    [
        (2.5, 2.5),
        (-7.0, 0.0),
        (99.0, 4.0),
        (float("nan"), 1.0),
        (float("inf"), 1.0),
        ("2", 2.0),
        ("x", 1.0),
        (None, 1.0),
    ],
)
def test_a_number_from_a_page_is_clamped_and_a_non_number_falls_back(value, expected):
    assert clamped(value, 0.0, 4.0, fallback=1.0) == expected


def test_chromium_flags_name_the_renderer_and_refuse_an_unknown_one():
    from leglab.app.bench.browser import NO_MSAA, chromium_flags

    assert "--use-angle=gles-egl" in chromium_flags() and NO_MSAA not in chromium_flags()
    assert "--use-angle=swiftshader" in chromium_flags("swiftshader", msaa=False)
    assert NO_MSAA in chromium_flags("swiftshader", msaa=False)
    with pytest.raises(ValueError, match="llvmpipe, swiftshader"):
        chromium_flags("vulkan")


def test_the_stream_rate_falls_to_what_its_cpu_budget_affords_and_comes_back(viewer):
    """Frames that cost more than the budget lower the rate to budget ÷ cost (never below MIN_RATE), with a
    fixed per-second cost (the 5 Hz panels) taken into account; cheap frames bring the full rate back."""
    from leglab.app.lab.viewer import MIN_RATE

    viewer.cpu_budget = 0.2  # cores
    per_frame, panels = 0.012, 0.05  # [s of CPU]: 0.012 × r + 0.05 = 0.2 at r = 12.5 Hz
    for _ in range(30):
        r = viewer.rate_now
        viewer._fit_rate(frames=round(r), cpu=per_frame * round(r) + panels, wall=1.0)
    assert 11.5 < viewer.rate_now < 13.5
    for _ in range(30):  # pages that cost ten times more: the floor holds
        viewer._fit_rate(frames=round(viewer.rate_now), cpu=1.0, wall=1.0)
    assert viewer.rate_now == pytest.approx(MIN_RATE, rel=1e-3)
    for _ in range(30):  # the pages left
        viewer._fit_rate(frames=round(viewer.rate_now), cpu=0.001 * viewer.rate_now, wall=1.0)
    assert viewer.rate_now == pytest.approx(viewer.rate, rel=1e-3)
    viewer._fit_rate(frames=0, cpu=0.0, wall=1.0)  # a paused stream changes nothing
    assert viewer.rate_now == pytest.approx(viewer.rate, rel=1e-3)


def test_a_page_camera_report_is_its_users_orbit_only_once_the_page_has_shown_ours():
    """A loaded machine delivered viser's initial camera pose after the settle window, and the follow camera
    took it for a user's orbit (4 m off). Until the page reports our offset once, other offsets are ignored;
    a report between our look-at and position messages (a frame's motion off) is not an orbit either."""
    st = ClientState(client=None)
    ours, base = st.camera_offset.copy(), np.array([2.0, 1.0, 0.3])
    st.take_camera_report(base + [4.2, 4.6, 2.75], base, stamp=1.0)  # viser's initial pose, late
    assert np.allclose(st.camera_offset, ours) and not st.camera_synced
    st.take_camera_report(base + ours, base, stamp=2.0)
    assert st.camera_synced and st.camera_seen == 2.0
    st.take_camera_report(base + ours + [0.02, 0.0, 0.0], base, stamp=2.1)  # mid-update, not an orbit
    assert np.allclose(st.camera_offset, ours)
    st.take_camera_report(base + [0.5, -2.0, 1.2], base, stamp=3.0)  # the user orbits
    assert np.allclose(st.camera_offset, [0.5, -2.0, 1.2])
    st.take_camera_report(base + [np.nan, 0.0, 0.0], base, stamp=4.0)  # a broken report changes nothing
    assert np.allclose(st.camera_offset, [0.5, -2.0, 1.2])
