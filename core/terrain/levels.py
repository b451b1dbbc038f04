"""The level curriculum over the terrain grid, and the switches that make it fair.

The standard rule (legged_gym, Isaac Lab, mjlab alike), judged when a world's episode ends: promote it a
level if it walked farther than half a tile from its start, else demote it if it covered less than half of
|cmd_xy| × episode_s; a world promoted past the top level goes to a random level. Each world keeps its
terrain column (type) for the whole run.

Its known flaws, each with a switch (`LevelCfg.fair()` turns them all on):
- `integrate_command`: the commanded distance is what the commands of this episode asked for (∫|cmd_xy| dt,
  plus the last command over the time a fall cut off), not the last command × the episode, which judges a
  robot told to stand and then walk by the walk alone (mjlab #934);
- `command_displacement`: the distance asked for is how far from its start a robot that tracked this episode's
  velocity commands would end, |∫ R(ψ) v_cmd dt| with ψ its heading, not the path length ∫|v_cmd| dt. A
  command that turns back (a new heading at a resample, or walking back along it) asks for little distance
  from the start, and the path-length rule demotes the robot that follows it: 12 % of the grid's episodes
  for a perfect tracker of its heading commands (`CommandCfg` defaults, 20 s episodes; it ends closer than
  half its path in 23 %, and walks the 4 m a promotion needs in about half of those);
- `spare_tracked_timeouts`: a world that timed out while tracking its commands well is never demoted, as one
  told to turn on the spot covers little ground (Isaac Lab #2245, unitree_rl_lab PR #60);
- `reassign = "histogram"`: a world past the top level goes to a level drawn from its type's current level
  distribution instead of a uniform one, so reassignment alone does not pull the levels to the middle
  (LeggedLab #42).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .grid import TerrainGrid

REASSIGN = ("uniform", "histogram")
TERRAIN_LABELS = ("terrain type", "terrain level")
"""the page's controls that send the selected world to a terrain type or a level of the grid"""


@dataclass
class LevelCfg:
    promote_fraction: float = 0.5
    """promote a world that walked farther than this fraction of a tile"""
    demote_fraction: float = 0.5
    """demote a world that covered less than this fraction of its commanded distance"""
    start_max_level: int = 5
    """worlds start at random levels 0..this (legged_gym's max_init_terrain_level)"""
    integrate_command: bool = False
    """judge against the distance this episode's commands asked for (fair), not the last command × episode"""
    command_displacement: bool = False
    """judge against how far from its start a robot that tracked the commands would end, |∫ R(ψ) v_cmd dt|,
    not the path length the commands asked for (fair; the commands are integrated either way)"""
    spare_tracked_timeouts: bool = False
    """never demote a world that timed out while tracking its command within `tracked_error` (fair)"""
    tracked_error: float = 0.25
    """mean planar velocity error below which a timed-out world tracked well [m/s]"""
    reassign: str = "uniform"
    """past the top level: 'uniform' random level (standard) or 'histogram': drawn from the type's levels"""
    reassign_uniform_share: float = 0.1
    """with 'histogram': the share of reassignments still drawn uniformly (keeps the low levels visited)"""

    @staticmethod
    def fair() -> LevelCfg:
        return LevelCfg(
            integrate_command=True,
            command_displacement=True,
            spare_tracked_timeouts=True,
            reassign="histogram",
        )

    def validate(self) -> None:
        if self.reassign not in REASSIGN:
            raise ValueError(f"unknown curriculum.reassign {self.reassign!r}; valid: {', '.join(REASSIGN)}")
        for name in ("promote_fraction", "demote_fraction", "tracked_error"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"curriculum.{name} must not be negative, got {getattr(self, name)}")
        if self.start_max_level < 0:
            raise ValueError(f"curriculum.start_max_level must not be negative, got {self.start_max_level}")


@dataclass
class LevelEvents:
    """What the curriculum did since the last `take_events()`."""

    promoted: int = 0
    demoted: int = 0
    stayed: int = 0
    reassigned: int = 0
    spared: int = 0
    """time-outs that would have been demoted but tracked well"""
    demoted_fell: int = 0
    """demotions of worlds whose episode ended in a fall"""
    demoted_short: int = 0
    """demotions of worlds that timed out short of half their commanded distance"""
    per_type: dict[str, list[int]] = field(default_factory=dict)
    """[promotions, demotions] per terrain type"""


class LevelCurriculum:
    def __init__(self, cfg: LevelCfg, grid: TerrainGrid, num_worlds: int, rng: np.random.Generator):
        cfg.validate()
        self.cfg, self.grid, self.rng = cfg, grid, rng
        rows, cols = grid.tile_levels.shape
        self.top = rows - 1
        # worlds take the columns in turn, one of each type first: the first worlds (those a session shows)
        # stand on every type, and each column gets its share of worlds
        by_type = [np.flatnonzero(grid.col_type == t) for t in range(len(grid.types))]
        order = [c[k] for k in range(max(map(len, by_type))) for c in by_type if k < len(c)]
        self.col = np.array(order)[np.arange(num_worlds) % cols]
        """each world's terrain column"""
        self.level = rng.integers(0, min(cfg.start_max_level, self.top) + 1, num_worlds)
        self.events = LevelEvents()

    @property
    def type_of(self) -> np.ndarray:
        """each world's terrain type, an index into grid.types (its column's)"""
        return self.grid.col_type[self.col]

    def origins(self, ids: np.ndarray) -> np.ndarray:
        """Tile centres (k, 3) worlds `ids` start from, at their current levels."""
        return self.grid.centres[self.level[ids], self.col[ids]]

    def commanded(
        self,
        cmd_dist: np.ndarray,
        last_cmd_xy: np.ndarray,
        lived_s: np.ndarray,
        episode_s: float,
        cmd_disp: np.ndarray | None = None,
        last_cmd_world: np.ndarray | None = None,
    ) -> np.ndarray:
        """The distance each world was told to cover [m] (per the `integrate_command` and
        `command_displacement` switches): `cmd_dist` ∫|v_cmd| dt [m] and `cmd_disp` (k, 2) ∫ R(ψ) v_cmd dt [m]
        so far, the last command in the body frame (k, 2) and in the world frame (k, 2) [m/s]. A fall answers
        for the rest of the episode at the last command."""
        rest = np.maximum(episode_s - lived_s, 0.0)
        if self.cfg.command_displacement:
            if cmd_disp is None or last_cmd_world is None:
                raise ValueError("curriculum.command_displacement needs the commanded displacement")
            return np.linalg.norm(cmd_disp + last_cmd_world * rest[:, None], axis=1)
        speed = np.linalg.norm(last_cmd_xy, axis=1)
        if self.cfg.integrate_command:
            return cmd_dist + speed * rest
        return speed * episode_s

    def update(
        self,
        ids: np.ndarray,
        walked: np.ndarray,
        commanded: np.ndarray,
        timed_out: np.ndarray,
        tracking_error: np.ndarray,
    ) -> None:
        """Move worlds `ids` whose episodes just ended: `walked` from their start [m], `commanded` [m]
        (see `commanded`), whether each timed out, and its mean planar velocity error [m/s]."""
        c = self.cfg
        up = walked > c.promote_fraction * self.grid.cfg.tile_m
        down = ~up & (walked < c.demote_fraction * commanded)
        spared = np.zeros_like(down)
        if c.spare_tracked_timeouts:
            spared = down & timed_out & (tracking_error <= c.tracked_error)
            down &= ~spared
        ev = self.events
        ev.promoted += int(up.sum())
        ev.demoted += int(down.sum())
        ev.stayed += int((~up & ~down).sum())
        ev.spared += int(spared.sum())
        ev.demoted_fell += int((down & ~timed_out).sum())
        ev.demoted_short += int((down & timed_out).sum())
        kinds = self.type_of[ids]
        for t, name in enumerate(self.grid.types):
            mine = kinds == t
            if mine.any():
                moved = ev.per_type.setdefault(name, [0, 0])
                moved[0] += int(up[mine].sum())
                moved[1] += int(down[mine].sum())
        before = self.level.copy()
        level = self.level[ids] + up.astype(np.int64) - down.astype(np.int64)
        past = level > self.top
        self.level[ids] = np.clip(level, 0, self.top)
        if past.any():
            ev.reassigned += int(past.sum())
            self.level[ids[past]] = self._reassign(ids[past], before)

    def _reassign(self, ids: np.ndarray, before: np.ndarray) -> np.ndarray:
        """New levels for worlds `ids` past the top; `before`: every world's level before this update."""
        if self.cfg.reassign == "uniform":
            return self.rng.integers(0, self.top + 1, ids.size)
        out = self.rng.integers(0, self.top + 1, ids.size)
        type_of = self.type_of
        for k, i in enumerate(ids):
            if self.rng.random() >= self.cfg.reassign_uniform_share:
                same = np.flatnonzero(type_of == type_of[i])
                out[k] = before[self.rng.choice(same)]
        return out

    def histogram(self) -> dict[str, list[int]]:
        """Worlds per level (0..top), per terrain type."""
        type_of = self.type_of
        return {
            name: np.bincount(self.level[type_of == t], minlength=self.top + 1).tolist()
            for t, name in enumerate(self.grid.types)
        }

    def mean_level(self) -> float:
        return float(self.level.mean())

    def mean_level_by_type(self) -> dict[str, float]:
        type_of = self.type_of
        return {name: float(self.level[type_of == t].mean()) for t, name in enumerate(self.grid.types)}

    def state(self) -> dict[str, list[int]]:
        """Each world's level and column, as plain lists (a checkpoint keeps them; `weights_only` loads them)."""
        return {"level": self.level.tolist(), "col": self.col.tolist()}

    def load_state(self, state: dict) -> None:
        """Take back `state()`; a checkpoint of another grid or world count is a ValueError."""
        level, col = np.asarray(state["level"], np.int64), np.asarray(state["col"], np.int64)
        if level.shape != self.level.shape or col.shape != self.col.shape:
            raise ValueError(
                f"the checkpoint's curriculum has {level.size} worlds, this run {self.level.size}"
            )
        if (
            level.min(initial=0) < 0
            or level.max(initial=0) > self.top
            or col.max(initial=0) >= len(self.grid.columns)
        ):
            raise ValueError("the checkpoint's curriculum does not fit this terrain grid")
        self.level[:], self.col[:] = level, col

    def take_events(self) -> LevelEvents:
        ev, self.events = self.events, LevelEvents()
        return ev


def terrain_controls(levels: LevelCurriculum | None) -> list:
    """The page's terrain controls, on a curriculum grid: a type and a level for the selected world."""
    from ..commands import Control

    if levels is None:
        return []
    types = tuple(levels.grid.types)
    kind, level = TERRAIN_LABELS
    return [
        Control(kind, "dropdown", options=types, default=types[0], folder="Terrain"),
        Control(level, "slider", 0, levels.top, 1, 0, folder="Terrain", refreshed=True),
    ]


def tile_values(grid: TerrainGrid | None, frame, k: int) -> dict[str, float | str]:
    """The terrain controls' values for shown world k of `frame` (its tile's type and level)."""
    if grid is None or frame.tiles is None:
        return {}
    row, col = (int(x) for x in frame.tiles[k])
    return {TERRAIN_LABELS[0]: grid.columns[col], TERRAIN_LABELS[1]: float(row)}
