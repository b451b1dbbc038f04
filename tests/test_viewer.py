"""The viewer's control refresh, without a browser: it must never put back a value a user just typed."""

import time
from types import SimpleNamespace

import numpy as np
import pytest

from leglab.app.lab import Change, Lab
from leglab.app.panels import clamped
from leglab.app.viewer import COMMAND_LABELS, ClientState, Viewer, free_port
from leglab.core.config import EnvCfg


@pytest.fixture
def viewer(tmp_path):
    lab = Lab(tmp_path, train_cfg=EnvCfg(num_envs=4), num_shown=2, record=False)
    v = Viewer(lab, port=free_port())
    yield v
    v.stop()
    lab.shutdown()


def test_refresh_leaves_a_users_edit_in_flight_and_shows_the_sims_changes(viewer):
    # viser sets a control's value before it calls our callback; a refresh in that window used to write
    # the sim's old value back, and the user's change was lost
    st = ClientState(client=None)
    st.handles = {label: SimpleNamespace(value=None) for label in (*COMMAND_LABELS, "gait")}
    viewer._sync_commands(st, force=True)
    world = int(viewer.lab.stream.worlds[0])
    sim_vx = viewer.lab.env.command.value(world, "vx")
    assert st.handles["vx"].value == pytest.approx(sim_vx, abs=1e-4)

    st.handles["vx"].value = 0.77  # the page's edit, not yet queued
    viewer._sync_commands(st)
    assert st.handles["vx"].value == 0.77

    viewer.lab.env.command.apply([world], "vx", 0.3)  # the sim's value moves (a resample, a change applied)
    viewer.lab.env.command.apply([world], "gait", "pace")
    viewer._sync_commands(st)
    assert st.handles["vx"].value == pytest.approx(0.3)
    assert st.handles["gait"].value == "pace"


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
            lab.queue.put(Change("command", np.array([0]), "vx", 0.42, reply))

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
    viewer.lab.stream.add_sink(frames.append)
    viewer.lab.start()
    deadline = time.monotonic() + 60
    while len(frames) < 30 and time.monotonic() < deadline:
        time.sleep(0.05)
    viewer.lab.paused.set()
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


def test_a_reply_never_overwrites_a_value_typed_after_its_change(viewer):
    st = ClientState(client=None)
    st.handles = {"vx": SimpleNamespace(value=0.3), "apply to all": SimpleNamespace(value=False)}
    callback = viewer._command_cb(st, "vx")

    callback(None)  # the page sent vx = 0.3
    first = viewer.lab.queue.get_nowait()
    st.handles["vx"].value = 0.45  # the user types on before the sim's reply to 0.3 comes back
    first.reply(viewer.lab.env.command.apply(first.worlds, "vx", first.value))
    assert st.handles["vx"].value == 0.45  # the old reply wrote 0.3 back, and the 0.45 change was lost

    st.handles["vx"].value = 5.0  # out of range: the page shows what the sim clamped it to
    callback(None)
    clamped = viewer.lab.queue.get_nowait()
    clamped.reply(viewer.lab.env.command.apply(clamped.worlds, "vx", clamped.value))
    sim_vx = float(viewer.lab.env.command.cmd[clamped.worlds[0], 0])
    assert sim_vx < 5.0 and st.handles["vx"].value == pytest.approx(sim_vx)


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
    from leglab.app.bench_browser import NO_MSAA, chromium_flags

    assert "--use-angle=gles-egl" in chromium_flags() and NO_MSAA not in chromium_flags()
    assert "--use-angle=swiftshader" in chromium_flags("swiftshader", msaa=False)
    assert NO_MSAA in chromium_flags("swiftshader", msaa=False)
    with pytest.raises(ValueError, match="llvmpipe, swiftshader"):
        chromium_flags("vulkan")
