"""Finding and loading checkpoints safely (weights_only=True), with errors a user can act on."""

from __future__ import annotations

import json
import re
from pathlib import Path

import torch

CKPT_RE = re.compile(r"^model_(\d+)\.pt$")


class CheckpointError(RuntimeError):
    """A run folder without a usable checkpoint; the message says what to do."""


def list_checkpoints(run_dir: Path) -> list[Path]:
    """Checkpoints in `run_dir`, oldest first."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        return []
    found = [(int(m.group(1)), p) for p in run_dir.iterdir() if (m := CKPT_RE.match(p.name))]
    return [p for _, p in sorted(found)]


def latest_checkpoint(run_dir: Path) -> Path:
    ckpts = list_checkpoints(run_dir)
    if not ckpts:
        raise CheckpointError(
            f"no checkpoint (model_*.pt) in {run_dir}; train first with `leglab train --run-dir {run_dir}`"
        )
    return ckpts[-1]


def load_checkpoint(path: Path) -> dict:
    try:
        d = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:
        raise CheckpointError(
            f"checkpoint {path} is corrupt or not a leglab checkpoint ({type(e).__name__}: {e})"
        ) from e
    if not isinstance(d, dict) or not ({"actor_state_dict", "student_state_dict"} & set(d)):
        raise CheckpointError(f"checkpoint {path} holds no actor weights")
    return d


def load_run_config(run_dir: Path) -> dict:
    p = Path(run_dir) / "config.json"
    if not p.is_file():
        raise CheckpointError(f"{run_dir} has no config.json; is it a leglab run folder?")
    try:
        return json.loads(p.read_text())
    except json.JSONDecodeError as e:
        raise CheckpointError(f"{p} is not valid JSON: {e}") from e


def save_atomic(obj: dict, path: Path) -> None:
    """Write to a temporary file and rename, so a kill mid-write never leaves a truncated checkpoint."""
    path = Path(path)
    tmp = path.with_suffix(".pt.tmp")
    try:
        torch.save(obj, tmp)
        tmp.replace(path)
    except BaseException as e:
        tmp.unlink(missing_ok=True)  # a full disk leaves no half-written file beside the good ones
        if isinstance(e, RuntimeError):  # torch's zip writer reports a failed write so
            raise OSError(f"{path.name}: {e}") from e
        raise
