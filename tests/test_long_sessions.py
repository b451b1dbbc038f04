"""Long and shared sessions: a full disk, a hostile page, view-only and token access, memory over time."""

import logging
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch
from pages import wait_until

from leglab.policies.checkpoints import load_checkpoint

LEGLAB = [sys.executable, "-m", "leglab"]


@pytest.fixture
def small_disk(tmp_path):
    """A real 40 MB filesystem (tmpfs), below the recorder's 64 MiB free-space guard; needs mount rights."""
    mnt = tmp_path / "disk"
    mnt.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=40m", "tmpfs", str(mnt)], capture_output=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a small filesystem here: {r.stderr.decode().strip()}")
    yield mnt
    subprocess.run(["umount", "-l", str(mnt)], check=False)


def fill(path: Path) -> None:
    """Write zeros into `path` until the filesystem refuses."""
    with path.open("wb") as f:
        try:
            while True:
                f.write(b"\0" * (1 << 20))
                f.flush()
        except OSError:
            pass
    try:  # the last partial block
        with path.open("ab") as f:
            while True:
                f.write(b"\0" * 4096)
                f.flush()
    except OSError:
        pass


def test_a_full_disk_stops_the_recorder_keeps_the_last_good_checkpoint_and_resume_goes_on(small_disk):
    run = small_disk / "run"
    cmd = [*LEGLAB, "train", "--num-envs", "16", "--iterations", "30", "--run-dir", str(run)]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 240
    while not (run / "model_0.pt").exists():
        assert p.poll() is None and time.time() < deadline, "no first checkpoint"
        time.sleep(0.005)
    p.send_signal(signal.SIGSTOP)  # hold it while the disk fills, so the next checkpoint meets a full disk
    filler = small_disk / "filler"
    fill(filler)
    p.send_signal(signal.SIGCONT)
    out, err = p.communicate(timeout=300)
    # training went on to its end, then said plainly that its final checkpoint could not be written
    assert p.returncode == 2, out + err
    assert "checkpoint" in err and "could not be written" in err and "last good checkpoint is" in err
    assert err.count("stopped: the disk is nearly full") == 1, err
    assert "not written" in err
    good = sorted(run.glob("model_*.pt"))
    assert good and not list(run.glob("*.tmp"))
    for ckpt in good:  # every checkpoint left is whole
        assert "actor_state_dict" in load_checkpoint(ckpt)
    last = max(int(c.stem.split("_")[1]) for c in good)
    # space again: --resume continues from the last good checkpoint
    filler.unlink()
    r = subprocess.run(
        [*LEGLAB, "train", "--num-envs", "16", "--iterations", "3", "--run-dir", str(run), "--resume"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    assert f"resuming from {run / f'model_{last}.pt'}" in r.stdout
    assert (run / f"model_{last + 3}.pt").exists()


@pytest.fixture
def lab_on_a_port(tmp_path):
    """A small training lab and its viewer; `make(access)` starts them, stopped at the end."""
    from leglab.app.lab.live import Lab
    from leglab.app.lab.viewer import Viewer, free_port
    from leglab.core.config import EnvCfg
    from leglab.policies.ppo_cfg import PPOCfg

    made = []

    def make(access=None):
        lab = Lab(
            tmp_path / "runs",
            train_cfg=EnvCfg(num_envs=8),
            num_shown=2,
            ppo=PPOCfg(num_steps_per_env=8),
            record=False,
        )
        viewer = Viewer(lab, port=free_port(), access=access)
        lab.start()
        viewer.start()
        made.append((lab, viewer))
        return lab, viewer

    yield make
    for lab, viewer in made:
        lab.shutdown()
        viewer.stop()


def files_outside(root: Path, runs: Path) -> dict[Path, float]:
    return {p: p.stat().st_mtime for p in root.rglob("*") if p.is_file() and runs not in p.parents}


def test_a_hostile_page_changes_nothing_it_should_not_and_other_pages_keep_streaming(
    lab_on_a_port, tmp_path, capsys
):
    import msgspec

    from leglab.app.bench.client import PageClient

    lab, viewer = lab_on_a_port()
    outside = tmp_path / "outside"
    outside.mkdir()
    torch.save(lab.trainer.runner.alg.save() | {"iter": 0}, outside / "model_0.pt")  # a real checkpoint
    (outside / "config.json").write_text((lab.run_dir / "config.json").read_text())
    before = files_outside(tmp_path, lab.runs_root)
    good, bad = PageClient(viewer.url), PageClient(viewer.url)
    for c in (good, bad):
        c.wait_for("checkpoint")
    values = [
        ("vx", "abc"),
        ("vx", float("nan")),
        ("vx", float("inf")),
        ("vx", -1e308),
        ("vx", [1, 2]),
        ("vx", {"a": 1}),
        ("vx", "9" * 100_000),
        ("vy", None),
        ("yaw rate", True),
        ("period", -5.0),
        ("amplitude", 1e9),
        ("speed", -1e9),
        ("speed", float("nan")),
        ("world", 10**12),
        ("world", -3),
        ("gait", "moonwalk"),
        ("gait", 7),
        ("gait", "x" * 1_000_000),
        ("checkpoint", "../outside/model_0.pt"),
        ("checkpoint", str(outside / "model_0.pt")),
        ("checkpoint", "/etc/passwd"),
        ("checkpoint", "a/" * 50_000),
        ("checkpoint", "\0"),
        ("t-SNE every [s]", 1e12),
    ]
    for label, value in values:
        bad.set_value(label, value)
    uuid = bad.controls["vx"]
    crafted = [
        {"type": "GuiUpdateMessage", "uuid": "no-such-control", "updates": {"value": 1.0}},
        {"type": "GuiUpdateMessage", "uuid": uuid, "updates": {"disabled": False, "value": 0.33}},
        {"type": "GuiUpdateMessage", "uuid": uuid, "updates": {"no_such_prop": 1}},
    ]
    for m in crafted:
        bad.send(m)
    flood = 3000
    for i in range(flood):  # a flood: the queue is bounded, the rest is refused
        bad.set_value("vx", 0.1 if i % 2 else -0.1)
    protocol = [
        msgspec.msgpack.encode({"type": "GuiUpdateMessage", "uuid": uuid}),  # no updates
        b"\x00\xffnot msgpack",
        msgspec.msgpack.encode([1, 2, 3]),
        msgspec.msgpack.encode({"type": "Nope"}),
    ]
    for raw in protocol:  # the last kinds end this page's connection; the server goes on
        try:
            bad.send(raw)
        except Exception:
            break
    time.sleep(3.0)
    frames = good.frames
    # beside a second test worker the flood's tail can hold the stream for a few seconds (seen once: no
    # frame in 2 s); a stream that stopped for good gets none in 15 s either
    wait_until(lambda: good.frames > frames, 15.0, "the other page still streams")
    assert lab.thread.is_alive() and viewer.thread.is_alive() and lab.mode == "train" and lab.policy is None
    cmd = lab.env.command
    assert np.all(np.isfinite(cmd.values)) and np.all(np.abs(cmd.cmd[:, 0]) <= 1.0)
    assert 0.1 <= lab.speed <= 4.0 and 0.0 <= lab.tsne_every <= 60.0
    assert files_outside(tmp_path, lab.runs_root) == before, "nothing outside the runs folder was written"
    refused = [c for c in lab.applied if isinstance(getattr(c, "result", None), Exception)]
    third = PageClient(viewer.url)  # and a new page still gets its controls
    third.wait_for("vx")
    with capsys.disabled():
        print(
            f"\nhostile page: {len(values)} bad values, {len(crafted)} crafted updates, {flood} flood updates "
            f"({lab.refused_full} refused: queue full), {len(protocol)} protocol-level messages; "
            f"{len(lab.applied)} reached the sim thread ({len(refused)} refused there, the rest clamped)"
        )
    for c in (good, bad, third):
        c.close()


def test_a_view_only_lab_and_a_token_refuse_a_crafted_change_on_the_server(lab_on_a_port):
    from leglab.app.bench.client import PageClient
    from leglab.app.lab.access import Access

    for access in (Access(view_only=True), Access(token="sesame")):
        lab, viewer = lab_on_a_port(access)
        page = PageClient(viewer.url)
        page.wait_for("vx")
        n = len(lab.applied)
        for label, value in (("vx", 0.77), ("save checkpoint", True), ("Reset", True), ("gait", "pace")):
            page.set_value(label, value)
        time.sleep(1.5)
        assert viewer.refused == 4 and len(lab.applied) == n, "nothing reached the sim"
        assert abs(float(lab.env.command.cmd[0, 0]) - 0.77) > 1e-6
        if access.token:
            page.set_value("token", "wrong")
            page.set_value("vx", 0.55)
            time.sleep(1.0)
            assert viewer.refused == 5
            page.set_value("token", "sesame")
            time.sleep(0.5)
            page.set_value("vx", 0.66)
            deadline = time.time() + 10
            while abs(float(lab.env.command.cmd[0, 0]) - 0.66) > 1e-6:
                assert time.time() < deadline, "the page with the token could not steer"
                time.sleep(0.05)
        page.close()


def test_serving_beyond_loopback_makes_a_token():
    from leglab.app.lab.access import Access, is_loopback

    assert is_loopback("127.0.0.1") and is_loopback("localhost") and not is_loopback("0.0.0.0")
    assert Access.for_host("127.0.0.1").initially_allowed()
    wide = Access.for_host("0.0.0.0")
    assert wide.token and len(wide.token) >= 12 and not wide.initially_allowed()
    assert "warning" in wide.banner("0.0.0.0") and wide.token in wide.banner("0.0.0.0")
    assert Access.for_host("0.0.0.0", token="mine").token == "mine"
    assert Access.for_host("0.0.0.0", view_only=True).token is None
    assert not wide.accepts(wide.token + "x") and wide.accepts(wide.token) and not wide.accepts(None)
    with pytest.raises(ValueError, match="--token"):
        Access.for_host("0.0.0.0", token=" ")


CHURN = """
import sys, time
from leglab.app.bench.client import PageClient
while True:
    c = PageClient(sys.argv[1], decode=False)
    time.sleep(0.6)
    c.close()
    print(1, flush=True)
    time.sleep(0.4)
"""


def rss_mb() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


@pytest.mark.slow
@pytest.mark.long
def test_soak_memory_stays_bounded_while_pages_churn_and_checkpoints_switch(tmp_path, capsys, caplog):
    """A training lab and a playing lab in one process, pages connecting and leaving every second, saves and
    checkpoint switches every few; resident memory after warm-up must stay within a bound.

    The suite runs a short form; LEGLAB_SOAK_ITERATIONS=1000 runs the long one (the closing note's figure).
    """
    import threading

    from leglab.app.lab.live import Lab
    from leglab.app.lab.source import Change
    from leglab.app.lab.viewer import Viewer, free_port
    from leglab.core.config import EnvCfg
    from leglab.policies.ppo_cfg import PPOCfg

    iterations = int(os.environ.get("LEGLAB_SOAK_ITERATIONS", "50"))
    crashed: list[str] = []  # exceptions no thread handled
    hook = threading.excepthook
    threading.excepthook = lambda args: crashed.append(f"{args.thread.name}: {args.exc_value!r}")
    runs = tmp_path / "runs"
    ppo = PPOCfg(num_steps_per_env=8, save_interval=10**6)
    lab = Lab(runs, train_cfg=EnvCfg(num_envs=16), num_shown=4, ppo=ppo, train_iterations=iterations)
    viewer = Viewer(lab, port=free_port())
    lab.start()
    viewer.start()
    stop = threading.Event()
    pages = [0]

    def churn(url: str) -> None:
        # the pages live in another process, as browsers do: this one's memory is the lab's alone
        p = subprocess.Popen([sys.executable, "-c", CHURN, url], stdout=subprocess.PIPE, text=True)
        stop.wait()
        p.terminate()
        pages[0] += len(p.communicate(timeout=30)[0].split())

    threads = [threading.Thread(target=churn, args=(viewer.url,), daemon=True)]
    threads[0].start()
    player = play_viewer = None
    samples: list[tuple[int, float]] = []
    saves = switches = 0
    t_next = time.time()
    try:
        while lab.mode == "train":
            it = lab.train_stats.iteration if lab.train_stats else 0
            if time.time() >= t_next:
                t_next = time.time() + 2.0
                lab.apply(Change("save checkpoint", True))
                saves += 1
                if player is None and list(lab.run_dir.glob("model_*.pt")):
                    player = Lab(runs, run_dir=lab.run_dir, num_shown=2)
                    play_viewer = Viewer(player, port=free_port())
                    player.start()
                    play_viewer.start()
                    threads.append(threading.Thread(target=churn, args=(play_viewer.url,), daemon=True))
                    threads[-1].start()
                elif player is not None:
                    choices = player.checkpoints()
                    player.apply(Change("checkpoint", choices[switches % len(choices)]))
                    switches += 1
                samples.append((it, rss_mb()))
            time.sleep(0.1)
        last = lab.train_stats.iteration
    finally:
        threading.excepthook = hook
        stop.set()
        for t in threads:
            t.join(timeout=5)
        for src, v in ((lab, viewer), (player, play_viewer)):
            if src is not None:
                src.shutdown()
                v.stop()
                src.close()
    warm = [m for it, m in samples if it >= iterations // 4]
    growth = max(warm) - warm[0]
    with capsys.disabled():
        print(
            f"\nsoak: {last + 1} iterations, {pages[0]} pages came and went, {saves} saves, {switches} switches; "
            f"RSS after warm-up {warm[0]:.0f} MB, peak {max(warm):.0f} MB (+{growth:.1f} MB); by iteration: "
            + ", ".join(f"{it}: {m:.0f}" for it, m in samples[:: max(len(samples) // 8, 1)])
        )
    assert last == iterations - 1, "training reached its last iteration"
    assert viewer.errors == 0 and (play_viewer is None or play_viewer.errors == 0), viewer.last_error
    assert switches >= 2 and saves >= 3
    assert growth < 100.0
    errors = [r.getMessage() for r in caplog.records if r.levelno >= logging.ERROR]
    assert not crashed and not errors, (crashed, errors)
