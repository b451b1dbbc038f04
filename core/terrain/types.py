"""The terrain types: each a function of the tile's vertex coordinates and a difficulty d ∈ [0, 1].

A type returns the tile's heights at its heightfield vertices and the boxes it adds on top (stairs,
obstacles and stepping stones need sharp edges, which a 0.1 m heightfield cannot give). Coordinates are
the tile's own, centred on its middle; every tile meets its neighbours at height 0 on its edge, and every
tile has a level platform at its centre where worlds start.

"up" and "down" are what a robot leaving the centre does: on `slope_up` and `stairs_up` it climbs out of a
pit (an inverted pyramid), on `slope_down` and `stairs_down` it walks down from a peak.

Ranges (d = 0 → d = 1) follow the issue, with seed 002's Table 4 inside them (slopes 0–0.2, steps
5–12 cm) and mjlab's terrain config for the shapes.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

PLATFORM_HALF_M = 1.0
"""half side of the level square at a tile's centre [m]"""
SPAWN_FLAT_M = 0.5
"""radius kept level around the centre of noise-like tiles (rough, gravel) [m], as the old rough terrain"""

SLOPE = (0.0, 0.4)
"""pyramid slope, rise over run"""
ROUGH_M = (0.02, 0.10)
"""random rough: heights uniform in [0, h] [m]"""
STEP_M = (0.05, 0.20)
"""stair step height [m]"""
STEP_WIDTH_M = 0.3
"""stair tread [m]"""
OBSTACLE_M = (0.05, 0.25)
"""discrete obstacles: box heights up to this [m]"""
OBSTACLES_PER_TILE = 20
OBSTACLE_SIDE_M = (0.5, 1.5)
"""obstacle footprint sides [m]"""
WAVE_M = (0.0, 0.2)
"""wave amplitude [m]"""
WAVELENGTH_M = 2.0
GRAVEL_M = (0.02, 0.06)
"""gravel: pebble heights up to this [m]"""
PEBBLE_RADIUS_M = (0.1, 0.2)
STONE_M = (0.8, 0.4)
"""stepping stone side [m] (shrinks as d grows)"""
GAP_M = (0.05, 0.4)
"""gap between stepping stones [m]"""
STONE_PIT_M = 0.5
"""depth of the pit between stepping stones [m]"""
# the start platform of `stones` is its middle 3 × 3 stones joined (1.0-1.25 m half side), not PLATFORM_HALF_M


def lerp(r: tuple[float, float], d: float) -> float:
    return float(r[0] + (r[1] - r[0]) * d)


@dataclass
class Tile:
    heights: np.ndarray
    """heightfield values at the tile's vertices (ny, nx) [m]"""
    boxes: list[tuple[float, float, float, float, float, float]] = field(default_factory=list)
    """boxes as (centre x, centre y, bottom z, top z, half x, half y) in tile coordinates [m]"""


TileFn = Callable[[np.ndarray, np.ndarray, float, float, np.random.Generator], Tile]
"""(x, y vertex coordinates (ny, nx) [m], d, tile side [m], rng) → Tile"""


def _cheb(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.maximum(np.abs(x), np.abs(y))


def flat(x, y, d, side, rng) -> Tile:
    return Tile(np.zeros_like(x))


def _pyramid(x, y, d, side) -> np.ndarray:
    """Height above the edge of a pyramid of slope(d) with the platform on top [m]."""
    run = side / 2 - np.maximum(_cheb(x, y), PLATFORM_HALF_M)
    return lerp(SLOPE, d) * np.maximum(run, 0.0)


def slope_up(x, y, d, side, rng) -> Tile:
    return Tile(-_pyramid(x, y, d, side))


def slope_down(x, y, d, side, rng) -> Tile:
    return Tile(_pyramid(x, y, d, side))


def rough(x, y, d, side, rng) -> Tile:
    # at d = 0 this is the old `rough` preset: uniform in [0, 2 cm] with a level patch at the start
    h = rng.uniform(0.0, lerp(ROUGH_M, d), x.shape)
    h[np.hypot(x, y) < SPAWN_FLAT_M] = 0.0
    return Tile(h)


def _steps(side: float) -> int:
    return max(int((side / 2 - PLATFORM_HALF_M) // STEP_WIDTH_M), 1)


def stairs_down(x, y, d, side, rng) -> Tile:
    # stacked squares, one per step: the k-th is k steps high and k treads in from the edge
    h, n = lerp(STEP_M, d), _steps(side)
    boxes = [
        (0.0, 0.0, 0.0, k * h, side / 2 - k * STEP_WIDTH_M, side / 2 - k * STEP_WIDTH_M)
        for k in range(1, n + 1)
    ]
    return Tile(np.zeros_like(x), boxes)


def stairs_up(x, y, d, side, rng) -> Tile:
    # a pit: the ground of the tile sits n steps down; each ring of treads is four boxes built up from it
    h, n = lerp(STEP_M, d), _steps(side)
    bottom, boxes = -n * h, []
    for k in range(n):
        outer, inner = side / 2 - k * STEP_WIDTH_M, side / 2 - (k + 1) * STEP_WIDTH_M
        top, mid, half = -k * h, (outer + inner) / 2, (outer - inner) / 2
        boxes += [(0.0, s * mid, bottom, top, outer, half) for s in (-1, 1)]
        boxes += [(s * mid, 0.0, bottom, top, half, inner) for s in (-1, 1)]
    heights = np.full_like(x, bottom)
    return Tile(heights, boxes)


def obstacles(x, y, d, side, rng) -> Tile:
    top = lerp(OBSTACLE_M, d)
    boxes, tries = [], 0
    while len(boxes) < OBSTACLES_PER_TILE and tries < 10 * OBSTACLES_PER_TILE:
        tries += 1
        hx, hy = rng.uniform(*OBSTACLE_SIDE_M, 2) / 2
        cx = rng.uniform(-side / 2 + hx, side / 2 - hx)
        cy = rng.uniform(-side / 2 + hy, side / 2 - hy)
        if abs(cx) < PLATFORM_HALF_M + hx and abs(cy) < PLATFORM_HALF_M + hy:
            continue  # the start stays clear
        boxes.append((cx, cy, 0.0, rng.uniform(0.5 * top, top), hx, hy))
    return Tile(np.zeros_like(x), boxes)


def waves(x, y, d, side, rng) -> Tile:
    # an egg crate: zero on every edge and at the centre whatever the amplitude
    k = 2 * np.pi / WAVELENGTH_M
    return Tile(lerp(WAVE_M, d) * np.sin(k * x) * np.sin(k * y))


def gravel(x, y, d, side, rng) -> Tile:
    # pebbles: rounded caps of random radius and height, dense enough to cover the tile
    top, cell = lerp(GRAVEL_M, d), float(x[0, 1] - x[0, 0])
    h = np.zeros_like(x)
    n = int(side * side / (np.mean(PEBBLE_RADIUS_M) ** 2 * np.pi) * 1.5)
    for cx, cy, r, z in zip(
        rng.uniform(-side / 2, side / 2, n),
        rng.uniform(-side / 2, side / 2, n),
        rng.uniform(*PEBBLE_RADIUS_M, n),
        rng.uniform(0.3 * top, top, n),
        strict=True,
    ):
        # only the vertices near the pebble: a cap of height z over radius r
        i0, i1 = np.searchsorted(y[:, 0], [cy - r - cell, cy + r + cell])
        j0, j1 = np.searchsorted(x[0], [cx - r - cell, cx + r + cell])
        q = 1.0 - ((x[i0:i1, j0:j1] - cx) ** 2 + (y[i0:i1, j0:j1] - cy) ** 2) / (r * r)
        h[i0:i1, j0:j1] = np.maximum(h[i0:i1, j0:j1], z * np.sqrt(np.clip(q, 0.0, 1.0)))
    h[np.hypot(x, y) < SPAWN_FLAT_M] = 0.0
    return Tile(h)


def stones(x, y, d, side, rng) -> Tile:
    # a pit with square stones on a lattice of pitch stone + gap centred on the tile; the platform is the
    # middle 3 × 3 stones joined, so the first ring of stones lies one gap from its edge, as all the others
    stone, gap = lerp(STONE_M, d), lerp(GAP_M, d)
    pitch = stone + gap
    # rings of stones out to a rim at least a tread wide, which starts one gap past the last ring
    n = max(int((side / 2 - STEP_WIDTH_M - stone / 2) // pitch), 1)
    platform, rim = pitch + stone / 2, n * pitch + stone / 2 + gap
    h = np.full_like(x, -STONE_PIT_M)
    h[_cheb(x, y) >= side / 2] = 0.0  # the tile's edge meets its neighbours at 0
    pit = -STONE_PIT_M
    boxes = [
        (i * pitch, j * pitch, pit, 0.0, stone / 2, stone / 2)
        for i in range(-n, n + 1)
        for j in range(-n, n + 1)
        if max(abs(i), abs(j)) > 1  # the middle 3 × 3 are the platform
    ]
    boxes.append((0.0, 0.0, pit, 0.0, platform, platform))
    mid, half = (rim + side / 2) / 2, (side / 2 - rim) / 2  # the rim: four boxes
    boxes += [(0.0, s * mid, pit, 0.0, side / 2, half) for s in (-1, 1)]
    boxes += [(s * mid, 0.0, pit, 0.0, half, rim) for s in (-1, 1)]
    return Tile(h, boxes)


TYPES: dict[str, TileFn] = {
    "flat": flat,
    "slope_up": slope_up,
    "slope_down": slope_down,
    "rough": rough,
    "stairs_up": stairs_up,
    "stairs_down": stairs_down,
    "obstacles": obstacles,
    "waves": waves,
    "gravel": gravel,
    "stones": stones,
}
"""terrain type name → tile function (the names users type)"""


def check_type(name: str) -> TileFn:
    if name not in TYPES:
        raise ValueError(f"unknown terrain type {name!r}; valid types: {', '.join(TYPES)}")
    return TYPES[name]
