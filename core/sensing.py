"""What the terrain looks like to a policy: height samples around the feet (the oracle's scan) and a map
around the trunk (seed 003's terrain samples), both read from the grid's `sensed` ground in the trunk's
heading frame. Off a grid the ground is at 0."""

from __future__ import annotations

import numpy as np

from .terrain import TerrainGrid

SCAN_OFFSETS = np.array([[0.0, 0.0], [0.1, 0.0], [-0.1, 0.0], [0.0, 0.1], [0.0, -0.1]])
"""the height scan's points around each foot, in the trunk's heading frame [m]"""

MAP_OFFSETS = np.stack(
    np.meshgrid(np.linspace(-0.5, 0.8, 14), np.linspace(-0.4, 0.4, 9), indexing="ij"), axis=-1
).reshape(-1, 2)
"""the height map's 14 × 9 points around the trunk (x-major), in its heading frame (x forward) [m]"""


def ground_around(
    grid: TerrainGrid | None, yaw: np.ndarray, origins: np.ndarray, offsets: np.ndarray
) -> np.ndarray:
    """The ground's height (N, K, P) [m] at `offsets` (P, 2), turned by each world's heading `yaw` (N,),
    around its `origins` (N, K, 2)."""
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    dx, dy = offsets[:, 0], offsets[:, 1]
    turned = np.stack([c * dx - s * dy, s * dx + c * dy], axis=-1)  # (N, P, 2)
    points = origins[:, :, None] + turned[:, None]  # (N, K, P, 2)
    return grid.height_at(points, sensed=True) if grid is not None else np.zeros(points.shape[:-1])


def height_scan(grid: TerrainGrid | None, yaw: np.ndarray, feet: np.ndarray) -> np.ndarray:
    """Each foot's height (N, F·P) above the ground at SCAN_OFFSETS around it, from feet (N, F, 3) [m]."""
    ground = ground_around(grid, yaw, feet[..., :2], SCAN_OFFSETS)
    return np.clip(feet[:, :, None, 2] - ground, -1.0, 1.0).reshape(len(feet), -1).astype(np.float32)


def height_map(
    grid: TerrainGrid | None, yaw: np.ndarray, trunk: np.ndarray, base_height: float
) -> np.ndarray:
    """The trunk's height (N, P) above each MAP_OFFSETS point, less its nominal `base_height`, from trunk
    positions (N, 3) [m]: 0 everywhere on flat ground at the nominal stance."""
    ground = ground_around(grid, yaw, trunk[:, None, :2], MAP_OFFSETS)[:, 0]
    return np.clip(trunk[:, None, 2] - ground - base_height, -1.0, 1.0).astype(np.float32)
