import numpy as np

from leglab.core.frames import Frame
from leglab.core.playout import PlayoutBuffer, interpolate


def frame(t: float, x: float, k: int = 2) -> Frame:
    q = np.zeros((k, 19))
    q[:, 0] = x
    q[:, 3] = 1.0
    z = np.zeros((k, 3))
    return Frame(
        t,
        int(t / 0.02),
        np.arange(k),
        q,
        np.zeros((k, 5)),
        ["trot"] * k,
        z,
        np.zeros((k, 12)),
        np.zeros((k, 4)),
    )


def test_interpolation_lerps_positions_and_keeps_unit_quaternions():
    a, b = frame(0.0, 0.0), frame(0.02, 0.1)
    b.qpos[:, 3:7] = [np.cos(0.5), 0, 0, np.sin(0.5)]
    m = interpolate(a, b, 0.01)
    assert np.allclose(m.qpos[:, 0], 0.05) and m.t == 0.01
    assert np.allclose(np.linalg.norm(m.qpos[:, 3:7], axis=1), 1.0)


def test_a_reset_world_snaps_instead_of_sweeping():
    a, b = frame(0.0, 0.0), frame(0.02, 0.0)
    b.qpos[1, :2] = [5.0, 5.0]  # world 1 went home
    m = interpolate(a, b, 0.01)
    assert np.allclose(m.qpos[1, :2], [5.0, 5.0]) and np.allclose(m.qpos[0, :2], 0.0)


def test_bursty_frames_play_out_as_a_steady_stream_of_new_poses():
    """Bursts of 24 steps in 0.5 s then a 0.3 s gap (a PPO update): at 30 Hz every tick shows a new pose."""
    buf = PlayoutBuffer(lag_s=0.6)
    events, wall, t, shown = [], 0.0, 0.0, []
    for _burst in range(8):
        for _ in range(24):
            t += 0.02
            events.append((wall, t))
            wall += 0.5 / 24
        wall += 0.3
    tick, i = 0.0, 0
    while tick < wall:
        while i < len(events) and events[i][0] <= tick:
            buf.push(frame(events[i][1], events[i][1]), events[i][0])
            i += 1
        f = buf.sample(1 / 30)
        if f is not None and tick > 2.0:  # after the first bursts have set the rate
            shown.append(f.t)
        tick += 1 / 30
    steps = np.diff(shown)
    assert len(shown) > 0.95 * (wall - 2.0) * 30  # a pose on (almost) every tick, gaps included
    assert np.all(steps > 0)  # always moving forward in sim time
    assert steps.max() < 4 * np.median(steps)  # no stall and jump across the update gap


def test_nothing_new_while_paused():
    buf = PlayoutBuffer(lag_s=0.1)
    for i in range(10):
        buf.push(frame(0.02 * (i + 1), 0.0), 0.02 * i)
    got = [buf.sample(0.5) for _ in range(5)]
    assert got[0] is not None and got[-1] is None


def play(buf: PlayoutBuffer, rollout_s: float, update_s: float, bursts: int, expect: bool) -> list[float]:
    """Sim times shown at 30 Hz while a source makes bursts of 24 steps over `rollout_s`, then updates for
    `update_s` (announcing each update's length, as the lab does, when `expect`)."""
    events, wall, t = [], 0.0, 0.0
    for _ in range(bursts):
        for _ in range(24):
            t += 0.02
            events.append((wall, t))
            wall += rollout_s / 24
        wall += update_s
        events.append((wall, None))  # the update is over
    shown, tick, i = [], 0.0, 0
    while tick < wall:
        while i < len(events) and events[i][0] <= tick:
            w, st = events[i]
            if st is None:
                if expect:
                    buf.expect_gap(update_s)
            else:
                buf.push(frame(st, st), w)
            i += 1
        f = buf.sample(1 / 30)
        if tick > wall / 2:  # past the first updates, which set the lag
            shown.append(np.nan if f is None else f.t)
        tick += 1 / 30
    return shown


def test_a_seconds_long_update_plays_on_when_the_source_announces_it():
    """A Transformer-XL's update takes seconds: told so, the buffer runs that far behind and a new pose
    shows on every tick through the update; untold, the page freezes for most of it."""
    told = play(PlayoutBuffer(lag_s=0.6), 1.8, 7.0, 16, expect=True)
    assert not np.isnan(told).any() and np.all(np.diff(told) > 0)
    untold = play(PlayoutBuffer(lag_s=0.6), 1.8, 7.0, 16, expect=False)
    still = np.isnan(untold) | (np.diff(untold, prepend=np.nan) <= 0)
    assert still.mean() > 0.5
