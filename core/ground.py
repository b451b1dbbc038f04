"""What the env keeps of its ground: a preset, or a terrain grid with each world's tile, and on `grid` the
level curriculum with what it judges (distance from the start, distance asked for, tracking error).

The env calls it at four points: a reset (`spawn`), a step (`track`, `faults`), an episode's end (`judge`,
before the reset) and the page's terrain controls (`send_to`).
"""

from __future__ import annotations

import numpy as np

from .config import EnvCfg
from .terrain import GRID, TerrainCfg, TerrainGrid, build_grid, get_terrain, is_preset, terrain_spec
from .terrain.levels import LevelCurriculum, terrain_controls

FELL_THROUGH_M = 0.3
"""a trunk this far below the ground under its feet fell through the terrain [m]"""
LAUNCHED_M_S = 20.0
"""a trunk faster than this was launched by a terrain edge [m/s]"""
SPAWN_SPREAD_M = 0.3
"""worlds start this far at most from their tile's centre, along x and y [m]"""


def to_world(v_body: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """Planar body-frame velocities (N, 2) turned into the world frame by headings `yaw` (N,) [rad]."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.stack([c * v_body[:, 0] - s * v_body[:, 1], s * v_body[:, 0] + c * v_body[:, 1]], axis=1)


class Ground:
    def __init__(self, cfg: EnvCfg, rng: np.random.Generator):
        n = cfg.num_envs
        self.cfg = cfg
        self.grid: TerrainGrid | None = None
        self.levels: LevelCurriculum | None = None
        if is_preset(cfg.terrain, cfg.terrain_level):
            self.preset = get_terrain(cfg.terrain)
        else:
            self.preset = TerrainCfg(cfg.terrain)  # a name and no friction of its own: the grid is the ground
            self.grid = build_grid(cfg.terrain, cfg.terrain_level, cfg.grid)
            if cfg.terrain == GRID:
                self.levels = LevelCurriculum(cfg.curriculum, self.grid, n, rng)
        self.origin = np.zeros((n, 3))
        """where each world's episode started: its tile's centre on a grid [m]"""
        self.cmd_dist = np.zeros(n)
        """the distance this episode's commands asked for so far [m]"""
        self.cmd_disp = np.zeros((n, 2))
        """where this episode's velocity commands would have carried a robot that tracked them, from its start,
        turned by its own heading (world frame) [m]"""
        self.track_err = np.zeros(n)
        """the planar velocity error summed over this episode [m/s · s]"""
        self.faults_total = 0
        """worlds reset because they fell through the ground or were launched by it"""
        self.off_map = 0
        """worlds that walked off the grid"""

    def spec(self) -> dict | None:
        """The ground as JSON, for a recording (None on a preset)."""
        return terrain_spec(self.cfg.terrain, self.cfg.terrain_level, self.cfg.grid)

    def spawn(self, ids: np.ndarray, qpos: np.ndarray, rng: np.random.Generator) -> None:
        """Worlds `ids` restart on their tile's platform, a little off its centre (qpos (k, nq) in place)."""
        self.cmd_dist[ids] = 0.0
        self.cmd_disp[ids] = 0.0
        self.track_err[ids] = 0.0
        if self.grid is None:
            return
        tiles = self.tiles_of(ids)
        self.origin[ids] = self.grid.centres[tiles[:, 0], tiles[:, 1]]
        qpos[:, :2] = self.origin[ids, :2] + rng.uniform(-SPAWN_SPREAD_M, SPAWN_SPREAD_M, (ids.size, 2))
        qpos[:, 2] += self.grid.height_at(qpos[:, :2])

    def height_above(self, trunk_z: np.ndarray, site_xpos: np.ndarray, feet: list[int]) -> np.ndarray:
        """Trunk height above the ground under the feet (sites `feet` of `site_xpos`) (N,) [m]: a step under
        the trunk is not a fall. Off a grid, the trunk's own height."""
        if self.grid is None:
            return trunk_z
        return trunk_z - self.grid.height_at(site_xpos[:, feet, :2]).mean(axis=1)

    def track(self, cmd: np.ndarray, base_lin_vel: np.ndarray, yaw: np.ndarray, dt: float) -> None:
        """One step of what the curriculum judges: distance and displacement asked for (`yaw` (N,) each
        trunk's heading [rad]), planar velocity error."""
        if self.levels is None:  # only the curriculum reads them
            return
        self.cmd_dist += np.linalg.norm(cmd[:, :2], axis=1) * dt
        self.cmd_disp += to_world(cmd[:, :2], yaw) * dt
        self.track_err += np.linalg.norm(base_lin_vel[:, :2] - cmd[:, :2], axis=1) * dt

    def faults(
        self, height: np.ndarray, world_vel: np.ndarray, xy: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """(fell through or launched, walked off the grid) per world; both counted."""
        if self.grid is None:
            none = np.zeros(height.shape, bool)
            return none, none
        bad = (height < -FELL_THROUGH_M) | (np.linalg.norm(world_vel, axis=1) > LAUNCHED_M_S)
        off = ~self.grid.on_grid(xy)
        self.faults_total += int(bad.sum())
        self.off_map += int(off.sum())
        return bad, off

    def judge(self, ids, xy, cmd_xy, yaw, lived_s, timed_out, dt: float) -> None:
        """The level curriculum's verdict on worlds `ids`, whose episodes just ended (before their reset)."""
        lv = self.levels
        if lv is None:
            return
        walked = np.linalg.norm(xy - self.origin[ids, :2], axis=1)
        asked = lv.commanded(
            self.cmd_dist[ids], cmd_xy, lived_s, self.cfg.episode_s, self.cmd_disp[ids], to_world(cmd_xy, yaw)
        )
        err = self.track_err[ids] / np.maximum(lived_s, dt)
        lv.update(ids, walked, asked, timed_out, err)

    def log(self) -> dict[str, float]:
        out: dict[str, float] = {}
        if self.grid is not None:
            out["Metrics/terrain_faults_total"] = float(self.faults_total)
            out["Metrics/off_map_total"] = float(self.off_map)
        if self.levels is not None:
            out["Curriculum/mean_level"] = self.levels.mean_level()
            for name, v in self.levels.mean_level_by_type().items():
                out[f"Curriculum/level_{name}"] = v
        return out

    def tiles_of(self, worlds: np.ndarray) -> np.ndarray | None:
        """(k, 2) the tile (row = level, column) each of `worlds` started its episode on; None off a grid."""
        if self.grid is None:
            return None
        if self.levels is not None:
            return np.stack([self.levels.level[worlds], self.levels.col[worlds]], axis=1)
        rows, cols = self.grid.tile_levels.shape
        return np.tile([rows // 2, cols // 2], (len(worlds), 1))

    def controls(self) -> list:
        return terrain_controls(self.levels)

    def move(self, worlds: np.ndarray, kind: str | None, level: float | None) -> None:
        """Put worlds on a terrain type and/or level of the curriculum grid (they restart there next)."""
        lv = self.levels
        if lv is None:
            raise ValueError("this lab's ground is not the terrain grid (--terrain grid)")
        if kind is not None:
            if kind not in self.grid.types:
                raise ValueError(
                    f"no terrain type {kind!r} on this grid; its types: {', '.join(self.grid.types)}"
                )
            cols = np.flatnonzero(self.grid.col_type == self.grid.types.index(kind))
            lv.col[worlds] = cols[worlds % len(cols)]
        if level is not None:
            if not np.isfinite(level):
                raise ValueError(f"terrain level must be a number, got {level}")
            lv.level[worlds] = int(np.clip(round(level), 0, lv.top))
