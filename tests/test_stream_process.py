"""The lab's stream in a process of its own (as `leglab serve` runs it): frames, controls, changes and their
replies cross the pipe, eight pages come and go together, and the lab's training never waits on them."""

import tempfile

import pytest
from pages import pages_on_their_own_worlds, wait_until

from leglab.app.bench.client import PageClient
from leglab.app.lab.live import Lab
from leglab.app.lab.stream_process import StreamProcess
from leglab.app.lab.viewer import free_port
from leglab.core.config import EnvCfg
from leglab.policies.ppo_cfg import PPOCfg

pytestmark = pytest.mark.slow


def test_eight_pages_on_a_stream_process_steer_their_own_worlds_and_hear_the_labs_replies():
    with tempfile.TemporaryDirectory() as tmp:
        lab = Lab(
            tmp, train_cfg=EnvCfg(num_envs=16), num_shown=8, ppo=PPOCfg(num_steps_per_env=8), record=False
        )
        stream = StreamProcess(lab, port=free_port())
        lab.start()
        stream.start()
        try:
            pages = pages_on_their_own_worlds(stream, 8)  # registered in the stream's process
            # a page's change crosses to the sim thread, for its own world only, clamped there
            world3 = int(lab.stream.worlds[3])
            pages[3].set_value("vx", 7.5)
            wait_until(lambda: lab.env.command.cmd[world3, 0] == 1.0, 20, "page 3's vx, clamped to 1.0")
            assert [bool(lab.env.command.held[int(w)]) for w in lab.stream.worlds[:8]] == [
                i == 3 for i in range(8)
            ]
            # the lab's answers come back to the page that asked: a refusal, and a checkpoint saved
            pages[5].set_value("checkpoint", "../../etc/passwd")
            wait_until(lambda: "checkpoint refused" in pages[5].notifications, 20, "the refusal's notice")
            assert lab.trainer is not None and lab.thread.is_alive()
            pages[6].set_value("save checkpoint", True)
            wait_until(lambda: "save checkpoint" in pages[6].notifications, 30, "the save's notice")
            assert "checkpoint refused" not in pages[6].notifications
            for page in pages:  # all at once
                page.close()
            wait_until(lambda: stream.num_clients == 0, 20, "every page dropped")
            n0, step0 = stream.frames_shown, lab.stream.step
            wait_until(
                lambda: lab.stream.step > step0 + 10 and stream.frames_shown > n0 + 3, 30, "training goes on"
            )
            assert stream.process.is_alive() and stream.errors == 0
            late = PageClient(stream.url)  # and a page that comes after them gets the robots
            wait_until(lambda: late.frames > 3, 30, "a late page's frames")
            late.close()
        finally:
            lab.shutdown()
            stream.stop()
        assert stream.process.exitcode == 0


def test_a_second_stream_on_a_taken_port_says_why_and_a_stream_that_dies_leaves_training_going():
    with tempfile.TemporaryDirectory() as tmp:
        lab = Lab(
            tmp, train_cfg=EnvCfg(num_envs=4), num_shown=2, ppo=PPOCfg(num_steps_per_env=8), record=False
        )
        port = free_port()
        first = StreamProcess(lab, port=port)
        lab.start()
        try:
            with pytest.raises(OSError, match="cannot listen"):
                StreamProcess(lab, port=port)
            first.process.kill()
            first.process.join(timeout=10)
            step0 = lab.stream.step
            wait_until(lambda: lab.stream.step > step0 + 20, 30, "training goes on without its stream")
            assert lab.thread.is_alive()
            wait_until(lambda: not first.host.thread.is_alive(), 10, "the host thread ends with its child")
        finally:
            first.stop()
            lab.shutdown()
