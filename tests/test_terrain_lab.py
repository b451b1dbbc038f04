"""Terrain in the lab: the page draws the ground the worlds walk on and the curriculum panel; the page's
terrain controls move the selected world; a recording keeps the terrain and the levels for replay and
render; a bounded learning run on the grid logs its levels."""

import json
import time

import imageio.v3 as iio
import numpy as np
import pytest
import torch
from pages import page_on

from leglab.app.lab.live import Lab
from leglab.app.lab.replay import ReplaySource
from leglab.app.lab.source import Change
from leglab.core.config import EnvCfg
from leglab.core.recording import read_recording
from leglab.core.terrain import GridCfg
from leglab.core.terrain.levels import TERRAIN_LABELS
from leglab.policies.ppo_cfg import PPOCfg

SMALL_GRID = GridCfg(rows=10, cols=10, border_m=5.0)


def grid_lab(tmp, record: bool = False, terrain: str = "grid") -> Lab:
    cfg = EnvCfg(num_envs=16, terrain=terrain, grid=SMALL_GRID)
    return Lab(tmp, train_cfg=cfg, num_shown=4, ppo=PPOCfg(num_steps_per_env=8), record=record)


def test_terrain_controls_send_the_selected_world_to_a_type_and_level(tmp_path):
    lab = grid_lab(tmp_path)
    labels = [c.label for c in lab.controls()]
    assert all(lab_ in labels for lab_ in TERRAIN_LABELS)
    env = lab.env
    results = []
    for label, value in ((TERRAIN_LABELS[0], "waves"), (TERRAIN_LABELS[1], 7.0)):
        lab.apply(Change(label, value, np.array([2]), results.append))
        lab._drain()
    assert results == [1, 1]
    r, c = env.tiles_of(np.array([2]))[0]
    assert env.grid.columns[c] == "waves" and r == 7
    # it restarted there: on the platform of that tile
    assert np.allclose(env.sim.qpos[2, :2], env.grid.centres[7, c, :2], atol=0.31)
    bad = []
    lab.apply(Change(TERRAIN_LABELS[0], "lava", np.array([2]), bad.append))
    lab._drain()
    assert isinstance(bad[0], ValueError) and "its types" in str(bad[0])
    lab.shutdown()


def test_a_recording_keeps_the_terrain_and_the_levels_for_replay_and_render(tmp_path):
    from leglab.app.lab.session import record_session
    from leglab.app.outputs.render import render_recording
    from leglab.core.env import VelocityEnv

    env = VelocityEnv(EnvCfg(num_envs=8, terrain="grid", grid=SMALL_GRID))
    _, rec = record_session(env, tmp_path / "session.rrd", 4, "cfg", None, None)
    env.command.hold({"vx": 0.0, "vy": 0.0, "yaw": 0.0})
    for _ in range(60):
        env.step(torch.zeros(8, 12))
    rec.close()
    back = read_recording(tmp_path / "session.rrd")
    assert back.terrain["name"] == "grid" and back.terrain["grid"]["cols"] == 10
    assert np.array_equal(back.frames[-1].tiles, env.tiles_of(np.arange(4)))
    assert np.array_equal(back.grid.surface, env.grid.surface)  # the same ground, rebuilt from its spec
    src = ReplaySource(back)
    hist, _, _ = src.curriculum()
    assert sum(map(sum, hist.values())) == 4
    # render draws the recorded ground: the robot stands on its tile, not on a plane at z = 0
    png = render_recording(tmp_path / "session.rrd", tmp_path / "still.png", 160, 120)
    flat = render_recording_on_flat(back, tmp_path)
    assert np.abs(iio.imread(png).astype(float) - iio.imread(flat).astype(float)).mean() > 2.0


def render_recording_on_flat(rec, tmp_path):
    from leglab.app.outputs.render import _frames_from_qpos, _write

    qpos = np.array([rec.frames[-1].qpos[0]])
    return _write(tmp_path / "flat.png", _frames_from_qpos(rec.robot.load_model(), qpos, 160, 120), 50.0)


@pytest.mark.slow
def test_a_few_iterations_on_the_grid_log_levels_and_keep_every_world_finite(tmp_path):
    from leglab.policies.train import Trainer

    cfg = EnvCfg(num_envs=64, terrain="grid", grid=SMALL_GRID)
    cfg.dr.enabled = True
    trainer = Trainer(cfg, PPOCfg(num_steps_per_env=24), tmp_path / "run", quiet=True)
    trainer.run(iterations=6)
    rows = [json.loads(line) for line in (tmp_path / "run" / "levels.jsonl").read_text().splitlines()]
    assert [r["iteration"] for r in rows] == list(range(6))
    assert all(sum(map(sum, r["histogram"].values())) == 64 for r in rows)
    moved = sum(r["events"]["promoted"] + r["events"]["demoted"] for r in rows)
    assert moved > 0  # episodes ended and were judged
    env = trainer.env
    assert np.isfinite(env.sim.qpos).all() and np.isfinite(env.get_observations()["critic"].numpy()).all()
    assert "mean_level" in trainer.last_stats.as_status()


@pytest.mark.slow
def test_the_page_draws_the_terrain_and_the_curriculum_panel(browser, tmp_path):
    shots = {}
    for terrain in ("flat", "grid"):
        lab = grid_lab(tmp_path / terrain, terrain=terrain)
        lab.paused.set()  # the same instant of both: the first frames
        with page_on(browser, lab) as (viewer, page):
            time.sleep(3.0)
            shots[terrain] = iio.imread(page.screenshot()).astype(float)
            if terrain == "grid":
                assert viewer.terrain_view.drawn >= 1  # the tiles under the shown worlds
                text = page.inner_text("body")
                assert all(label in text for label in TERRAIN_LABELS)
                deadline, clicked = time.time() + 30, False
                while page.locator(".js-plotly-plot").count() == 0:  # the curriculum panel
                    assert time.time() < deadline, "no curriculum panel"
                    if not clicked and time.time() > deadline - 25:
                        page.get_by_text("Training", exact=True).first.click()  # a closed folder
                        clicked = True
                    time.sleep(0.2)
    assert np.abs(shots["grid"] - shots["flat"]).mean() > 3.0


def test_a_resumed_curriculum_run_goes_on_from_its_levels(tmp_path):
    from leglab.policies.train import Trainer

    cfg = EnvCfg(num_envs=16, terrain="grid", grid=SMALL_GRID)
    first = Trainer(cfg, PPOCfg(num_steps_per_env=8), tmp_path / "run", quiet=True)
    first.env.levels.level[:] = np.arange(16) % 10  # as if learned
    first.run(iterations=1)
    saved = first.env.levels.state()
    again = Trainer(
        EnvCfg(num_envs=16, terrain="grid", grid=SMALL_GRID),
        PPOCfg(num_steps_per_env=8),
        tmp_path / "run",
        resume=True,
        quiet=True,
    )
    assert again.env.levels.state() == saved
    env = again.env
    tiles = env.tiles_of(np.arange(16))
    assert np.allclose(env.ground.origin, env.grid.centres[tiles[:, 0], tiles[:, 1]])
