"""Ground for the worlds.

- `presets`: the flat plane and seed 001's test terrains (rock, moss, snow, sand; `rough`, the BC
  curriculum's 2 cm stage), each one heightfield with its own friction.
- `types`: the terrain types as functions of a difficulty d ∈ [0, 1] (slopes, stairs, obstacles, waves,
  gravel, stepping stones, random rough).
- `grid`: levels × types in one model, the ground of the level curriculum (`--terrain grid`).

A name given as `EnvCfg.terrain` is a preset, a type (a grid of that one type at `EnvCfg.terrain_level`),
or `grid`. `flat` and `rough` are presets as well as types: with no level they stay the presets, so old
runs load as they trained (the `rough` preset is the `rough` type at level 0: heights in [0, 2 cm]).
"""

from .grid import DEFAULT_PROPORTIONS, GridCfg, TerrainGrid
from .presets import TERRAINS, TerrainCfg, apply_terrain, get_terrain
from .types import TYPES, check_type

GRID = "grid"


def terrain_names() -> list[str]:
    """Every name `--terrain` takes."""
    return list(dict.fromkeys([*TERRAINS, *TYPES, GRID]))


def check_terrain(name: str, level: int | None = None) -> None:
    """A ValueError listing the valid names for an unknown terrain, or naming a level that has no meaning."""
    if name not in terrain_names():
        raise ValueError(f"unknown terrain {name!r}; valid terrains: {', '.join(terrain_names())}")
    if level is not None and name not in TYPES:
        raise ValueError(f"--level applies to a terrain type ({', '.join(TYPES)}), not to {name!r}")


def is_preset(name: str, level: int | None) -> bool:
    """Whether `name` at `level` is one of the preset grounds (no grid)."""
    return name in TERRAINS and (level is None or name not in TYPES)


def build_grid(name: str, level: int | None, grid: GridCfg) -> TerrainGrid | None:
    """The grid `name` at `level` stands for (None for a preset): what an env and a replay both build."""
    if is_preset(name, level):
        return None
    if name == GRID:
        return TerrainGrid.curriculum(grid)
    return TerrainGrid.single(grid, name, level or 0)


def terrain_spec(name: str, level: int | None, grid: GridCfg) -> dict | None:
    """The ground as JSON (a recording's): None for a preset, else what `grid_from_spec` rebuilds it from."""
    from dataclasses import asdict

    return None if is_preset(name, level) else {"name": name, "level": level, "grid": asdict(grid)}


def grid_from_spec(spec: dict | None) -> TerrainGrid | None:
    """Rebuild a recorded ground (the tiles' shapes are seeded, so it is the same ground)."""
    if not spec:
        return None
    return build_grid(spec["name"], spec.get("level"), GridCfg(**spec.get("grid", {})))


__all__ = [
    "DEFAULT_PROPORTIONS",
    "GRID",
    "TERRAINS",
    "TYPES",
    "GridCfg",
    "TerrainCfg",
    "TerrainGrid",
    "apply_terrain",
    "build_grid",
    "grid_from_spec",
    "terrain_spec",
    "check_terrain",
    "check_type",
    "get_terrain",
    "is_preset",
    "terrain_names",
]
