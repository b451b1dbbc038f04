"""The recording format: its version and every entity path, named once for the writer and the reader."""

from __future__ import annotations

from pathlib import Path

import numpy as np

APP_ID = "leglab"
FORMAT_VERSION = 2
"""1: qpos, commands, velocity, torques, latents, rewards; 2 adds gait, contacts, status, t-SNE, meta"""


class RecordingError(ValueError):
    """A file that is not a readable leglab recording; the message names the file."""


class Paths:
    """Every entity path of the format."""

    CONFIG = "/config"
    ROBOT = "/leglab/robot"
    """the robot id (format 1), or its config as JSON with the MJCF inlined (format 2)"""
    META = "/leglab/meta"
    GROUND = "/world/ground"
    TERRAIN = "/world/terrain"
    TSNE = "/tsne"
    TRAIN = "/train"
    STEP = "/frame/step"
    ITERATION = "/frame/iteration"
    LATENT_NEURONS = "/latent_neurons"
    REWARDS = "/rewards"
    STATUS = "/status"
    PER_WORLD = ("qpos", "command", "gait", "velocity", "torques", "contacts", "latents", "tile")
    """per-world series: /state/<kind>/w<k> for qpos, /<kind>/w<k> for the rest"""
    PER_WORLD_HEAD = {kind: "/state/qpos" if kind == "qpos" else f"/{kind}" for kind in PER_WORLD}

    @staticmethod
    def world(k: int) -> str:
        return f"/world/w{k}"

    @staticmethod
    def body(k: int, name: str) -> str:
        return f"/world/w{k}/{name}"

    @classmethod
    def series(cls, kind: str, k: int) -> str:
        return f"{cls.PER_WORLD_HEAD[kind]}/w{k}"

    @classmethod
    def reward(cls, name: str) -> str:
        return f"{cls.REWARDS}/{name}"

    @classmethod
    def status(cls, key: str) -> str:
        return f"{cls.STATUS}/{key}"

    @classmethod
    def parse(cls, path: str) -> tuple[str, str] | None:
        """(kind, key) of a per-frame series: ('qpos', '3'), ('rewards', 'collision'), ('step', '')…"""
        if path == cls.STEP:
            return "step", ""
        if path == cls.ITERATION:
            return "iteration", ""
        head, _, last = path.rpartition("/")
        for kind, kind_head in cls.PER_WORLD_HEAD.items():
            if head == kind_head and last.startswith("w") and last[1:].isdigit():
                return kind, last[1:]
        if head in (cls.REWARDS, cls.STATUS):
            return head.lstrip("/"), last
        return None


def part_path(first: Path, n: int) -> Path:
    """Part `n` (2, 3, …) of the session whose first file is `first`: session.rrd → session_part2.rrd."""
    return first.with_name(f"{first.stem}_part{n}{first.suffix}")


def session_parts(first: Path) -> list[Path]:
    """`first` and its parts that exist, in order (a size-capped session is written in parts)."""
    first = Path(first)
    found = []
    for p in first.parent.glob(f"{first.stem}_part*{first.suffix}"):
        n = p.stem.rpartition("_part")[2]
        if n.isdigit():
            found.append((int(n), p))
    return [first] + [p for _, p in sorted(found)]


def wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    return np.concatenate([q[..., 1:], q[..., :1]], axis=-1)
