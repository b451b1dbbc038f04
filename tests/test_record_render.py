"""Recording to .rrd (read back with rerun's own reader), replay frames, headless render, HTML export."""

import subprocess
import sys
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest
from rerun.chunk import RrdReader

from leglab.app.cli import main
from leglab.core.recording import RecordingError, read_recording

LEGLAB = [sys.executable, "-m", "leglab"]
RERUN = Path(sys.executable).parent / "rerun"


@pytest.fixture(scope="module")
def recorded_run(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("rec") / "run"
    assert main(["train", "--num-envs", "16", "--iterations", "3", "--run-dir", str(d)]) == 0
    return d


def rows_by_entity(path: Path) -> dict[str, int]:
    rows: dict[str, int] = {}
    for ch in RrdReader(path).stream():
        if not ch.is_static:
            rows[ch.entity_path] = rows.get(ch.entity_path, 0) + ch.num_rows
    return rows


def test_session_rrd_holds_transforms_at_10_hz_and_scalars(recorded_run):
    rrd = recorded_run / "session.rrd"
    rows = rows_by_entity(rrd)
    steps = len(range(0, 3 * 24, 5))  # iterations × steps per env, one in 5 (10 Hz of sim at dt 0.02 s)
    for body in ("trunk", "FL_calf", "RR_thigh"):
        assert rows[f"/world/w0/{body}"] == steps, body
    assert rows["/world/w15/trunk"] == steps
    assert "/world/w16/trunk" not in rows, "16 worlds are shown by default"
    for ent in (
        "/rewards/track_lin_vel_xy_exp",
        "/command/w0",
        "/velocity/w0",
        "/torques/w3",
        "/latents/w0",
        "/latent_neurons/unit_5",
        "/state/qpos/w0",
        "/train/steps_per_s",
    ):
        assert rows.get(ent, 0) > 0, ent
    static = {ch.entity_path for ch in RrdReader(rrd).stream() if ch.is_static}
    assert {"/config", "/leglab/robot", "/world/w0/trunk"} <= static


def test_rerun_verifies_the_file(recorded_run):
    r = subprocess.run(
        [str(RERUN), "rrd", "verify", str(recorded_run / "session.rrd")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stdout + r.stderr


def test_quaternions_are_xyzw(recorded_run):
    frames = read_recording(recorded_run / "session.rrd").frames
    q_wxyz = frames[-1].qpos[0, 3:7]
    for ch in RrdReader(recorded_run / "session.rrd").stream():
        if ch.entity_path == "/world/w0/trunk" and not ch.is_static:
            last = ch
    quat = np.array(last.to_record_batch().column("Transform3D:quaternion")[-1].as_py())[0]
    assert np.allclose(quat, np.r_[q_wxyz[1:], q_wxyz[0]], atol=1e-6)


def test_replay_rebuilds_frames(recorded_run):
    rec = read_recording(recorded_run / "session.rrd")
    frames = rec.frames
    assert rec.robot.name == "quadruped" and len(frames) == len(range(0, 72, 5))  # 10 Hz of 72 steps
    assert rec.robot.num_joints == 12 and "<mujoco" in rec.robot.xml  # the model travels with the file
    assert frames[0].qpos.shape == (16, 19) and frames[0].latents is not None
    assert frames[-1].t > frames[0].t
    assert not np.allclose(frames[0].qpos, frames[-1].qpos), "the robots moved"


@pytest.mark.parametrize("content", [b"", b"hello, not a recording", b"\x00" * 1000])
def test_non_rerun_file_is_a_clear_error(tmp_path, content):
    bad = tmp_path / "bad.rrd"
    bad.write_bytes(content)
    with pytest.raises(RecordingError, match="bad.rrd"):
        read_recording(bad)


def test_truncated_recording_still_replays(recorded_run, tmp_path):
    data = (recorded_run / "session.rrd").read_bytes()
    cut = tmp_path / "cut.rrd"
    cut.write_bytes(data[: int(len(data) * 0.9)])
    try:
        assert len(read_recording(cut).frames) > 0
    except RecordingError as e:
        assert "cut.rrd" in str(e)


def test_sigkill_leaves_a_recording_that_replays(tmp_path, sigkill_training):
    d = sigkill_training(tmp_path / "killed", iterations=500)
    rec = read_recording(d / "session.rrd")
    robot, frames = rec.robot.name, rec.frames
    assert robot == "quadruped"
    assert len(frames) >= (25 * 24 - 200) / 5, "frames up to (about) the kill are there, at 10 Hz"


def test_render_writes_mp4_with_frames_that_change(recorded_run, tmp_path):
    out = tmp_path / "video.mp4"
    assert (
        main(
            [
                "render",
                "--run-dir",
                str(recorded_run),
                "--out",
                str(out),
                "--seconds",
                "1",
                "--width",
                "160",
                "--height",
                "120",
            ]
        )
        == 0
    )
    frames = iio.imread(out)
    assert frames.shape[0] == 50 and frames.shape[1:3] == (120, 160)
    assert frames[0].std() > 5.0, "not blank"
    assert np.abs(frames[-1].astype(float) - frames[0].astype(float)).mean() > 0.5, "frames change over time"


def test_render_still_and_recording(recorded_run, tmp_path):
    png = tmp_path / "frame.png"
    assert (
        main(
            [
                "render",
                "--run-dir",
                str(recorded_run),
                "--out",
                str(png),
                "--seconds",
                "0.2",
                "--width",
                "96",
                "--height",
                "64",
            ]
        )
        == 0
    )
    assert iio.imread(png).shape[:2] == (64, 96)
    mp4 = tmp_path / "rec.mp4"
    assert (
        main(
            [
                "render",
                "--rrd",
                str(recorded_run / "session.rrd"),
                "--out",
                str(mp4),
                "--width",
                "96",
                "--height",
                "64",
            ]
        )
        == 0
    )
    assert iio.imread(mp4).shape[0] == len(range(0, 72, 5))  # a frame per recorded frame, at 10 fps


def test_render_without_checkpoint_is_a_clear_error(tmp_path, capsys):
    assert main(["render", "--run-dir", str(tmp_path), "--out", str(tmp_path / "v.mp4")]) == 2
    assert "no checkpoint" in capsys.readouterr().err


def test_export_html_is_one_self_contained_page(recorded_run, tmp_path):
    out = tmp_path / "page.html"
    assert main(["export-html", str(recorded_run / "session.rrd"), "--out", str(out)]) == 0
    html = out.read_text()
    assert "playbackPath" in html and "http://" not in html.split("<head>")[1][:2000]
    assert len(html) > 100_000


def test_frames_round_trip_through_a_recording_field_by_field(tmp_path):
    """Everything a frame holds comes back: gaits, contacts, status, latents, rewards; and t-SNE snapshots."""
    from leglab.app.lab.session import record_session
    from leglab.core.config import EnvCfg
    from leglab.core.env import VelocityEnv
    from leglab.core.frames import Embedding

    cfg = EnvCfg(num_envs=6, seed=1)
    cfg.commands.gaits = ("trot", "pace", "bound")
    env = VelocityEnv(cfg)
    stream, recorder = record_session(env, tmp_path / "session.rrd", 4, "a test")
    recorder.flush_every = 7  # several flushes, one of them partial
    frames = []
    stream.add_sink(frames.append)
    rng = np.random.default_rng(0)
    latents = rng.normal(size=(6, 8)).astype(np.float32)
    stream.latent_source = lambda: latents
    emb = Embedding(rng.normal(size=(5, 2)).astype(np.float32), ["vx~0", "vx>0.3", "vx~0", "vx<-0.3", "vx~0"])
    import torch

    for i in range(20):
        if i == 10:  # training status arrives from iteration 3 on
            stream.iteration, stream.status = 3, {"iteration": 3.0, "mean_reward": 1.25, "fraction_done": 0.5}
            recorder.log_tsne(i * env.dt, emb)
        env.step(torch.from_numpy(rng.normal(size=(6, 12)).astype(np.float32)))
    recorder.close()
    assert len({g for f in frames for g in f.gait}) > 1 and any(f.contacts.any() for f in frames)

    rec = read_recording(tmp_path / "session.rrd")
    assert rec.robot.name == "quadruped" and rec.gait_names == env.gait_names and "a test" in rec.config_text
    assert len(rec.frames) == len(frames)
    for a, b in zip(frames, rec.frames, strict=True):
        assert b.t == pytest.approx(a.t, abs=1e-9) and b.step == a.step and b.iteration == a.iteration
        np.testing.assert_array_equal(b.worlds, a.worlds)
        np.testing.assert_array_equal(b.qpos, a.qpos)
        for name in ("command", "velocity", "torques", "contacts", "latents"):
            np.testing.assert_array_equal(getattr(b, name), getattr(a, name), err_msg=name)
        assert b.gait == a.gait
        assert b.rewards == pytest.approx(a.rewards)
        assert set(b.status) == {"iteration", "mean_reward", "fraction_done"}
        if a.status:
            assert b.status == pytest.approx(a.status)
        else:
            assert all(np.isnan(v) for v in b.status.values())
    ((t, got),) = rec.tsne
    assert t == pytest.approx(10 * env.dt) and got.labels == emb.labels
    np.testing.assert_allclose(got.points, emb.points)


@pytest.mark.parametrize("robot", ['{"name": "x", "joint_names": ["a"]}', "no-such-robot"])
def test_a_recording_with_an_unreadable_robot_is_a_clear_error(tmp_path, robot):
    import rerun as rr

    path = tmp_path / "odd.rrd"
    rec = rr.RecordingStream("leglab")
    rec.save(str(path))
    rec.log("/leglab/robot", rr.TextDocument(robot), static=True)
    rec.set_time("sim_time", duration=0.1)
    rec.log("/state/qpos/w0", rr.Scalars(np.zeros(19)))
    rec.flush()
    rec.disconnect()
    with pytest.raises(RecordingError, match="odd.rrd"):
        read_recording(path)


def _recorded_env(tmp_path, steps: int, **kw):
    import torch

    from leglab.app.lab.session import record_session
    from leglab.core.config import EnvCfg
    from leglab.core.env import VelocityEnv

    env = VelocityEnv(EnvCfg(num_envs=4, seed=2))
    stream, recorder = record_session(env, tmp_path / "session.rrd", 2, "rate test", **kw)
    recorder.flush_every = 5
    every = []
    stream.add_sink(every.append)
    rng = np.random.default_rng(0)
    for _ in range(steps):
        env.step(torch.from_numpy(rng.normal(size=(4, 12)).astype(np.float32)))
    recorder.close()
    return recorder, every


def test_the_recording_rate_keeps_frames_at_that_rate_of_sim_time(tmp_path):
    recorder, every = _recorded_env(tmp_path, 40, rate_hz=12.5)  # dt 0.02 s: one frame in 4
    rec = read_recording(tmp_path / "session.rrd")
    assert [f.step for f in rec.frames] == [f.step for f in every[::4]]
    assert np.allclose(np.diff([f.t for f in rec.frames]), 0.08)
    with pytest.raises(ValueError, match="rate must be positive"):
        _recorded_env(tmp_path / "bad", 1, rate_hz=0.0)


def test_a_size_cap_rolls_to_numbered_parts_drops_the_middle_ones_and_replay_reads_them_all(tmp_path):
    from leglab.app.lab.replay import ReplaySource
    from leglab.core.recording import session_parts

    # each part holds the scene (about 1 MB for 2 quadrupeds), so a 4 MB cap rolls at about every flush
    recorder, every = _recorded_env(tmp_path, 60, max_gb=0.004)
    parts = session_parts(tmp_path / "session.rrd")
    assert len(parts) >= 2 and parts == recorder.parts and parts[1].name.startswith("session_part")
    assert recorder.thinned >= 1 and len(parts) <= 4
    assert sum(p.stat().st_size for p in parts) <= 0.004e9 + parts[-1].stat().st_size
    for p in parts:  # each part is a whole recording on its own
        assert read_recording(p).robot.name == "quadruped"
    rec = read_recording(tmp_path / "session.rrd")
    steps = [f.step for f in rec.frames]
    assert steps == sorted(steps) and steps[0] == every[0].step and steps[-1] == every[-1].step
    assert len(steps) < len(every)  # the thinned middle is gone
    assert "MB in" in recorder.describe() and "older removed" in recorder.describe()
    source = ReplaySource(rec)
    assert len(source.frames) == len(rec.frames)
    # a fresh session moves the old one aside with its parts
    from leglab.core.recording import fresh_session_path

    fresh_session_path(tmp_path)
    assert not (tmp_path / "session.rrd").exists()
    assert len(session_parts(tmp_path / "session.1.rrd")) == len(parts)
