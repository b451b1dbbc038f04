"""The viewer's control refresh, without a browser: it must never put back a value a user just typed."""

from types import SimpleNamespace

import pytest

from leglab.app.lab import Lab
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
