"""The preset grounds: the flat plane, or a heightfield with its own friction (seed 001's test terrains).

A terrain is friction plus a height map. `TerrainCfg.heights()` is the one place a height map is made, so
a later terrain generator (slopes, stairs, curricula of difficulty) adds a `kind` and its own height
function here; `apply_terrain` turns any height map into the MuJoCo heightfield that replaces the floor.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np


@dataclass(frozen=True)
class TerrainCfg:
    name: str
    friction: float | None = None
    """foot-ground sliding friction μ; None keeps the task's per-world randomised range"""
    roughness_cm: float = 0.0
    """height of the random bumps [cm] (uniform in [0, roughness] per cell); 0 is the flat plane"""
    kind: str = "uniform"
    """height-map generator: 'uniform' random bumps (legged_gym's random_uniform_terrain)"""
    size_m: float = 24.0
    """side of the square heightfield [m]; worlds start at its centre and walk at most ~20 m in 20 s"""
    cell_m: float = 0.1
    """heightfield resolution [m]"""
    flat_radius_m: float = 0.5
    """flat patch around the start, so every world spawns on level ground [m]"""
    seed: int = 0
    """seed of the height map (the same terrain for every world and every run)"""

    @property
    def rough(self) -> bool:
        return self.roughness_cm > 0.0

    def heights(self) -> np.ndarray:
        """Height map (n, n) [m], rows along y, columns along x, centred on the origin."""
        n = int(round(self.size_m / self.cell_m)) + 1
        if self.kind != "uniform":
            raise ValueError(f"unknown terrain kind {self.kind!r}; valid kinds: uniform")
        rng = np.random.default_rng(self.seed)
        h = rng.uniform(0.0, self.roughness_cm / 100.0, (n, n))
        xs = np.linspace(-self.size_m / 2, self.size_m / 2, n)
        r = np.hypot(xs[None, :], xs[:, None])
        h[r < self.flat_radius_m] = 0.0
        return h


TERRAINS: dict[str, TerrainCfg] = {
    t.name: t
    for t in (
        TerrainCfg("flat"),
        # seed 001, section 5: high/low friction × rough/flat; the rough ones are unseen by flat-ground policies
        TerrainCfg("rock", friction=1.0, roughness_cm=3.0, seed=1),
        TerrainCfg("moss", friction=0.3, roughness_cm=3.0, seed=2),
        TerrainCfg("snow", friction=0.3),
        TerrainCfg("sand", friction=1.0),
        # seed 001's stage-3 training ground: rough, friction left to the task's randomisation
        TerrainCfg("rough", roughness_cm=2.0, seed=3),
    )
}


def get_terrain(name: str) -> TerrainCfg:
    if name not in TERRAINS:
        raise ValueError(f"unknown terrain {name!r}; valid terrains: {', '.join(TERRAINS)}")
    return TERRAINS[name]


def apply_terrain(spec: mujoco.MjSpec, terrain: TerrainCfg, floor: str = "floor") -> None:
    """Turn the spec's floor geom into a heightfield of `terrain.heights()` (a flat terrain leaves it alone)."""
    if not terrain.rough:
        return
    h = terrain.heights()
    top = float(h.max())
    n = h.shape[0]
    spec.add_hfield(
        name="terrain",
        # MuJoCo scales the normalised map by size[2]; size[3] is the solid base below z = 0
        size=[terrain.size_m / 2, terrain.size_m / 2, max(top, 1e-4), 0.1],
        nrow=n,
        ncol=n,
        userdata=(h / max(top, 1e-9)).ravel().tolist(),
    )
    geom = spec.geom(floor)
    if geom is None:
        raise ValueError(f"no floor geom {floor!r} in the robot's MJCF")
    geom.type = mujoco.mjtGeom.mjGEOM_HFIELD
    geom.hfieldname = "terrain"
