"""`leglab serve`: start the sim thread and the browser lab, print the URL, run until Ctrl-C."""

from __future__ import annotations

import signal
import time
from pathlib import Path

from ...core.config import EnvCfg
from ...policies.ppo_cfg import PPOCfg
from .access import Access
from .live import Lab
from .stream_process import StreamProcess
from .viewer import STREAM_CPU_SHARE, Viewer, check_port


def serve(
    cfg: EnvCfg,
    run_dir: Path | None,
    host: str,
    port: int,
    shown: int,
    minutes: float | None,
    runs: Path,
    record: bool = True,
    record_hz: float | None = None,
    record_max_gb: float | None = None,
    access: Access | None = None,
    ppo: PPOCfg | None = None,
    stream_cpu: float = STREAM_CPU_SHARE,
    stream_process: bool = True,
) -> None:
    check_port(host, port)  # before minutes of setup, not after
    print("building the simulation…", flush=True)
    lab = Lab(
        runs,
        run_dir=run_dir,
        train_cfg=cfg if run_dir is None else None,
        num_shown=shown,
        train_minutes=minutes,
        record=record,
        record_hz=record_hz,
        record_max_gb=record_max_gb,
        ppo=ppo,
    )
    access = access or Access()
    if stream_process:  # the pages' stream in a process of its own: it does not take the training's GIL
        viewer = StreamProcess(lab, host=host, port=port, access=access, cpu_share=stream_cpu)
    else:
        viewer = Viewer(lab, host=host, port=port, access=access, cpu_share=stream_cpu)
    lab.start()
    viewer.start()
    what = (
        f"playing {run_dir}"
        if run_dir
        else f"training {lab.env.robot.name} {' '.join(cfg.commands.gaits) or cfg.gait} ({cfg.action.kind}) → {lab.run_dir}"
    )
    print(f"leglab lab: {viewer.url}  ({what}; Ctrl-C to stop)", flush=True)
    if access.banner(host):
        print(access.banner(host), flush=True)
    if lab.recorder is not None:
        rate = f"{lab.recorder.rate_hz:g} frames/s of sim time" if lab.recorder.rate_hz else "every step"
        print(f"recording to {lab.recorder.path} ({rate})", flush=True)

    def _terminate(signum, frame):
        raise KeyboardInterrupt

    signal.signal(
        signal.SIGTERM, _terminate
    )  # `kill` stops the lab as Ctrl-C does: save, close the recording
    try:
        while lab.thread.is_alive():
            time.sleep(0.5)
    except KeyboardInterrupt:
        print("\nstopping…", flush=True)
    finally:
        lab.shutdown()
        if lab.trainer is not None:
            print(f"saved {lab.trainer.save()}", flush=True)
        lab.close()
        viewer.stop()
