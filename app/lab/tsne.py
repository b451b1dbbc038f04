"""t-SNE of policy latents in a background thread, so the sim never waits for it."""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from ...core.frames import Embedding

if TYPE_CHECKING:
    from ...core.env import VelocityEnv


def embed(latents: np.ndarray, labels: list[str], seed: int = 0) -> Embedding:
    from sklearn.manifold import TSNE

    x = np.asarray(latents, dtype=np.float32)
    if x.ndim != 2 or len(labels) != x.shape[0]:
        raise ValueError(
            f"latents must be (M, H) with one label each; got {x.shape} and {len(labels)} labels"
        )
    if x.shape[0] < 5:
        raise ValueError(f"t-SNE needs at least 5 samples, got {x.shape[0]}")
    perplexity = float(min(30.0, (x.shape[0] - 1) / 3))
    pts = TSNE(
        n_components=2, perplexity=perplexity, init="pca", random_state=seed, max_iter=500
    ).fit_transform(x)
    return Embedding(pts.astype(np.float32), list(labels))


class TsneWorker:
    """Collects labelled latent samples; `request()` embeds them on a worker thread and calls `on_result`."""

    def __init__(self, on_result: Callable[[Embedding], None], max_samples: int = 600):
        self.samples: deque[tuple[np.ndarray, str]] = deque(maxlen=max_samples)
        self.on_result = on_result
        self.on_error: Callable[[Exception], None] = lambda e: None
        self._busy = threading.Lock()
        self.last: Embedding | None = None

    def add(self, latents: np.ndarray, labels: list[str]) -> None:
        for z, lab in zip(latents, labels, strict=True):
            self.samples.append((np.asarray(z, np.float32), lab))

    def request(self) -> bool:
        """Start an embedding unless one is running; returns whether one started."""
        if not self._busy.acquire(blocking=False):
            return False
        data = list(self.samples)
        thread = threading.Thread(target=self._run, args=(data,), daemon=True, name="tsne")
        thread.start()
        return True

    def _run(self, data) -> None:
        try:
            emb = embed(np.stack([z for z, _ in data]), [lab for _, lab in data]) if data else None
            if emb is None:
                raise ValueError("no latent samples yet")
            self.last = emb
            self.on_result(emb)
        except Exception as e:  # report to the page, never to the sim thread
            self.on_error(e)
        finally:
            self._busy.release()


def vx_label(vx: float) -> str:
    """Bin a commanded forward velocity for colouring: 'vx<-0.3', 'vx~0', 'vx>0.3'."""
    return "vx<-0.3" if vx < -0.3 else ("vx>0.3" if vx > 0.3 else "vx~0")


TSNE_LABELS = ("auto", "gait", "command", "terrain", "level")
"""what the t-SNE panel's points are labelled by; auto: the gait for a gait-conditioned policy, else vx"""


def tsne_labels(env: VelocityEnv, ids: np.ndarray, by: str) -> list[str]:
    """One label per world of `ids`: its gait, vx command, terrain type or terrain level."""
    if by == "auto":
        by = "gait" if env.cfg.commands.gaits else "command"
    if by == "gait":
        return [env.gait_names[i] for i in env.command.gait_idx[ids]]
    if by in ("terrain", "level"):
        tiles = env.ground.tiles_of(ids)
        if tiles is None:  # a preset: one ground for every world
            return [env.cfg.terrain] * len(ids)
        if by == "level":
            return [f"level {r}" for r in tiles[:, 0]]
        return [env.grid.columns[c] for c in tiles[:, 1]]
    return [vx_label(float(v)) for v in env.command.cmd[ids, 0]]
