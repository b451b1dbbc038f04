"""Long and shared sessions: a full disk, a hostile page, view-only and token access, memory over time."""

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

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
    cmd = [*LEGLAB, "train", "--num-envs", "16", "--iterations", "80", "--run-dir", str(run)]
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
