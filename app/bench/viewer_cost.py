"""`leglab bench --viewer`: what the browser lab's stream costs training, with headless pages in their own
process, streaming and paused iterations alternating in one lab."""

from __future__ import annotations

import multiprocessing
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from ...core.config import EnvCfg


@dataclass
class _Phase:
    """What the lab's iterations of one phase of `viewer_train_sps` (streaming or paused) took."""

    seconds: float = 0.0
    iterations: int = 0
    cpu_s: float = 0.0
    """CPU seconds of the lab's whole process"""
    rollout_s: float = 0.0
    update_s: float = 0.0


def viewer_train_sps(
    cfg: EnvCfg, iterations: int, shown: int = 16, clients: int = 1, in_thread: bool = False
) -> tuple[float, dict]:
    """train_sps with the browser lab streaming `shown` worlds to `clients` headless pages, and beside it
    (`viewer_alone_sps`) the same lab's training with its stream paused, the two alternating an iteration at
    a time: this machine's speed drifted by 15-25 % between the bench's stages, more than the stream costs.

    The pages run in their own process, as a browser's tabs would (reading eight pages' messages in the
    lab's process would bill the lab for the pages' work), and each picks its own world, so each gets its
    own plots and paths.

    The stream runs as `leglab serve` runs it: in a process of its own (`in_thread`: a thread of the lab's
    process, as `--stream-in-thread`).

    Where the stream's cost lands, per phase (streaming, and `viewer_alone_*` paused): the rollout's and the
    update's seconds per iteration, and the cores the lab's process used (`viewer_lab_cores`); beside them
    the cores the pages' own process used (`viewer_pages_cores`).
    """
    from ..lab.live import Lab
    from ..lab.stream_process import StreamProcess
    from ..lab.viewer import Viewer, free_port

    ctx = multiprocessing.get_context("spawn")
    timed = {True: _Phase(), False: _Phase()}  # streaming or paused
    now = [timed[False]]  # the phase the iteration running now counts to
    with tempfile.TemporaryDirectory() as d:
        lab = Lab(Path(d), train_cfg=cfg, num_shown=shown, record=False)
        viewer = (Viewer if in_thread else StreamProcess)(lab, port=free_port())
        viewer.start()
        ready, go, stop, out = ctx.Event(), ctx.Event(), ctx.Event(), ctx.Queue()
        pages = ctx.Process(
            target=_pages, args=(viewer.url, clients, shown, ready, go, stop, out), daemon=True
        )
        pages.start()
        try:
            if not ready.wait(120):
                raise RuntimeError("the headless pages never connected")
            time.sleep(1.0)
            lab.trainer.quiet = True
            lab.trainer.run(iterations=1)  # and the stream's rate settles to its budget meanwhile
            go.set()
            frames = cores = 0.0

            def parts(s) -> None:
                now[0].rollout_s += s.collect_s
                now[0].update_s += s.learn_s

            lab.trainer.listeners.append(parts)
            for i in range(2 * iterations):
                on = i % 2 == 1
                now[0] = timed[on]
                viewer.streaming.set() if on else viewer.streaming.clear()
                f0, t0, c0 = viewer.frames_shown, time.perf_counter(), time.process_time()
                lab.trainer.run(iterations=1)
                dt = time.perf_counter() - t0
                timed[on].seconds += dt
                timed[on].iterations += 1
                timed[on].cpu_s += time.process_time() - c0
                if on:
                    frames += viewer.frames_shown - f0
                    cores += viewer.cpu_used * dt
            registered = viewer.num_clients
            per_it = lab.trainer.ppo.num_steps_per_env * cfg.num_envs
        finally:
            viewer.streaming.set()
            go.set()
            stop.set()
            pages.join(timeout=30)
            viewer.stop()
            lab.shutdown()
        nan = float("nan")
        received, alive, page_cores = out.get(timeout=10) if pages.exitcode == 0 else (nan, 0, nan)
        sps = {on: per_it * t.iterations / t.seconds for on, t in timed.items()}
        wall = timed[True].seconds
        info = {}
        for on, name in ((True, "viewer"), (False, "viewer_alone")):
            t = timed[on]
            info[f"{name}_lab_cores"] = t.cpu_s / t.seconds
            info[f"{name}_rollout_s_per_it"] = t.rollout_s / t.iterations
            info[f"{name}_update_s_per_it"] = t.update_s / t.iterations
        info |= {
            "viewer_pages_cores": page_cores,
            "viewer_alone_sps": sps[False],
            "viewer_fps": frames / wall,
            "viewer_stream_cores": cores / wall,
            "client_mb_per_s": received / 1e6 / wall / clients,
            "pages_alive": alive,
            "pages_registered": registered,
            "viewer_stream": "thread" if in_thread else "process",
        }
        return sps[True], info


def _pages(url: str, n: int, shown: int, ready, go, stop, out) -> None:
    """The pages' process: open `n`, each on world i mod `shown`; from `go` to `stop`, count what arrives."""
    from .client import PageClient

    pages = [PageClient(url) for _ in range(n)]
    for i, page in enumerate(pages):
        page.wait_for("world", timeout=120)
        if i:  # world 0 is every page's default
            page.set_value("world", i % shown)
    for page in pages:
        page.decode = False  # from here on the pages only drain what arrives, as the one-page figure did
    ready.set()
    go.wait()
    b0, c0, t0 = sum(p.bytes for p in pages), time.process_time(), time.perf_counter()
    stop.wait()
    cores = (time.process_time() - c0) / (time.perf_counter() - t0)
    out.put((sum(p.bytes for p in pages) - b0, sum(not p.closed.is_set() for p in pages), cores))
    for page in pages:
        page.close()
