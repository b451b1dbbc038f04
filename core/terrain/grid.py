"""The terrain grid: rows of difficulty levels × columns of terrain types, in one MuJoCo model.

Levels run along x (row r is level r), types along y, with a level border around the tiles. The whole grid
is one heightfield that replaces the robot's floor, plus the boxes the sharp-edged types add; every world
of the batch shares it and stands on its own tile (worlds of one batch never touch each other).
`surface` is the same ground as a height map, for spawning, heights under the trunk and the page;
`sensed` is what the policy's height map and scan read (a fine heightfield's cracks kept, see `sense_min`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from itertools import groupby

import mujoco
import numpy as np
from scipy.ndimage import minimum_filter

from .types import PLATFORM_HALF_M, TYPES, check_type

# seed 002's Table 4 (stairs up 0.5, down 0.5, slope up 2.5, down 1, plane 0.5), then the other types at
# the plane's share
DEFAULT_PROPORTIONS = {
    "slope_up": 2.5,
    "slope_down": 1.0,
    "stairs_up": 0.5,
    "stairs_down": 0.5,
    "flat": 0.5,
    "rough": 0.5,
    "obstacles": 0.5,
    "waves": 0.5,
    "gravel": 0.5,
    "stones": 0.5,
}


@dataclass
class GridCfg:
    rows: int = 10
    """difficulty levels; row r has difficulty r / (rows − 1)"""
    cols: int = 20
    """terrain columns, shared among the types by `proportions` (seed 003: a 20 × 10 grid)"""
    proportions: dict[str, float] = field(default_factory=lambda: dict(DEFAULT_PROPORTIONS))
    """terrain type → share of the columns"""
    tile_m: float = 8.0
    """side of a tile [m]"""
    border_m: float = 10.0
    """level ground around the tiles [m]; a world walking off the grid's outer tiles stays on ground"""
    cell_m: float = 0.1
    """heightfield resolution [m]"""
    seed: int = 0
    """seed of the tiles' random shapes (the same grid for every world and run)"""
    boxes: bool = False
    """stairs, obstacles and stepping stones as box geoms with exact vertical edges; off, they are drawn
    into the heightfield, where an edge rises over one cell. Boxes cost physics 4-16× per tile type
    (MuJoCo processes every geom of the model in every step), so they are off by default"""
    fine_types: tuple[str, ...] = ("stones",)
    """types drawn into a heightfield of their own at `fine_cell_m` (with `boxes` off): in the 0.1 m one a
    stepping stones' gap opens 0.2 m wide or not at all, where levels 0-3 ask for 0.05-0.17 m. A heightfield
    costs a foot only the cells under it, where boxes for the stones alone cost the grid's physics 40 %"""
    fine_cell_m: float = 0.025
    """resolution of the `fine_types`' heightfield [m]"""
    sense_min: bool = True
    """the height map and scan read, at each vertex of a fine heightfield, its lowest point within half a
    cell: a stepping stones' crack narrower than a cell shows at its nearest vertex, where reading the
    vertex alone sees one only when a vertex falls into it (off: the vertex's own height, as `surface`)"""

    def validate(self, robot_length_m: float = 0.0) -> None:
        """A one-line ValueError naming the field that makes the grid unbuildable."""
        for name in ("rows", "cols"):
            if getattr(self, name) < 1:
                raise ValueError(f"grid.{name} must be at least 1, got {getattr(self, name)}")
        for name in ("tile_m", "cell_m", "fine_cell_m"):
            if not getattr(self, name) > 0:
                raise ValueError(f"grid.{name} must be positive [m], got {getattr(self, name)}")
        if self.border_m < 0:
            raise ValueError(f"grid.border_m must not be negative [m], got {self.border_m}")
        for t in self.fine_types:
            check_type(t)
        step = self.cell_m / self.fine_cell_m
        if abs(step - round(step)) > 1e-6:
            raise ValueError(f"grid.fine_cell_m {self.fine_cell_m} m must divide grid.cell_m {self.cell_m} m")
        for t, p in self.proportions.items():
            check_type(t)
            if p < 0 or not np.isfinite(p):
                raise ValueError(f"grid.proportions[{t!r}] must be a non-negative number, got {p}")
        if not sum(self.proportions.values()) > 0:
            raise ValueError("grid.proportions sum to zero: give at least one terrain type a share")
        smallest = max(2 * PLATFORM_HALF_M, 2 * robot_length_m)
        if self.tile_m < smallest:
            raise ValueError(
                f"grid.tile_m {self.tile_m} m is too small: a tile must hold the start platform and the robot "
                f"({smallest:.2f} m)"
            )
        if self.cell_m > self.tile_m / 8:
            raise ValueError(f"grid.cell_m {self.cell_m} m is too coarse for {self.tile_m} m tiles")

    def columns(self) -> list[str]:
        """The type of each column: `cols` shared by the proportions (largest remainder, in table order)."""
        shares = {t: p for t, p in self.proportions.items() if p > 0}
        total = sum(shares.values())
        quota = {t: self.cols * p / total for t, p in shares.items()}
        count = {t: int(q) for t, q in quota.items()}
        by_rest = sorted(shares, key=lambda t: quota[t] - count[t], reverse=True)
        for t in by_rest[: self.cols - sum(count.values())]:
            count[t] += 1
        return [t for t in shares for _ in range(count[t])]


@dataclass
class FineField:
    """A finer heightfield over a run of columns: the ground MuJoCo collides with there."""

    heights: np.ndarray
    """(ny, nx) [m] at vertices `xs` × `ys`"""
    xs: np.ndarray
    ys: np.ndarray
    step: int
    """fine cells per coarse cell"""
    rows: slice
    """the coarse vertices its tiles own, along y"""
    cols: slice
    """along x"""


def _raise(xs: np.ndarray, ys: np.ndarray, heights: np.ndarray, box, grow: float) -> None:
    """Lift the vertices of `heights` (at `xs` × `ys`) within `grow` [m] of a box's footprint to its top; `box`
    is (centre x, centre y, bottom z, top z, half x, half y) [m]."""
    bx, by, _, hi, hx, hy = box
    i0, i1 = np.searchsorted(ys, [by - hy - grow, by + hy + grow])
    j0, j1 = np.searchsorted(xs, [bx - hx - grow, bx + hx + grow])
    heights[i0:i1, j0:j1] = np.maximum(heights[i0:i1, j0:j1], hi)


def _add_hfield(spec: mujoco.MjSpec, name: str, heights: np.ndarray, size: np.ndarray) -> str:
    """A heightfield asset of `heights` (ny, nx) [m] spanning `size` (x, y) [m]; its geom sits at the lowest
    height."""
    lo, hi = float(heights.min()), float(heights.max())
    span = max(hi - lo, 1e-4)
    ny, nx = heights.shape
    spec.add_hfield(
        name=name,
        # MuJoCo scales the normalised map by size[2] from the geom's z; size[3] is the solid base below
        size=[size[0] / 2, size[1] / 2, span, 0.5],
        nrow=ny,
        ncol=nx,
        userdata=((heights - lo) / span).astype(np.float32).ravel(),
    )
    return name


def _copy_contact(src: mujoco.MjsGeom, dst: mujoco.MjsGeom) -> None:
    """Give a terrain geom the floor's contact properties and look."""
    for attr in ("friction", "condim", "solref", "solimp", "priority", "contype", "conaffinity", "rgba"):
        setattr(dst, attr, getattr(src, attr))
    dst.material = src.material


class TerrainGrid:
    """A built grid: its heightfield, boxes, surface map and the centre of every tile."""

    def __init__(self, cfg: GridCfg, columns: list[str], tile_levels: np.ndarray, num_levels: int):
        self.cfg, self.columns = cfg, list(columns)
        self.tile_levels = np.asarray(tile_levels, np.int64)
        """the level of each tile (rows, cols)"""
        self.num_levels = num_levels
        rows, cols = self.tile_levels.shape
        if cols != len(self.columns):
            raise ValueError(f"{cols} tile columns but {len(self.columns)} column types")
        self.types = list(dict.fromkeys(self.columns))
        """the distinct types, in column order"""
        self.col_type = np.array([self.types.index(t) for t in self.columns])
        tile, border, cell = cfg.tile_m, cfg.border_m, cfg.cell_m
        self.size = np.array([rows * tile + 2 * border, cols * tile + 2 * border])
        """the grid's extent along x and y [m], centred on the origin"""
        nx, ny = (int(round(s / cell)) + 1 for s in self.size)
        self.xs = -self.size[0] / 2 + cell * np.arange(nx)
        self.ys = -self.size[1] / 2 + cell * np.arange(ny)
        self.heights = np.zeros((ny, nx))
        """heightfield at its vertices (ny, nx) [m], rows along y"""
        boxes = []
        self.box_tiles: list[tuple[int, int]] = []
        """the tile each box belongs to"""
        self.centres = np.zeros((rows, cols, 3))
        """the start point at the centre of each tile (rows, cols, 3) [m]"""
        runs = self._fine_runs()
        fine_cols = {c for a, b in runs for c in range(a, b)}  # drawn by their fine heightfield below
        for r in range(rows):
            for c in range(cols):
                if c not in fine_cols:
                    tile_boxes = self._draw(r, c, self.xs, self.ys, self.heights)
                    boxes += tile_boxes
                    self.box_tiles += [(r, c)] * len(tile_boxes)
        self.boxes = np.array(boxes, np.float64).reshape(-1, 6)
        """(k, 6): centre x, centre y, bottom z, top z, half x, half y [m]"""
        if not cfg.boxes:
            # drawn into the heightfield, a box covers the vertices within half a cell of it: a gap narrower
            # than a cell closes instead of becoming a trench a cell wide on each side
            for box in self.boxes:
                _raise(self.xs, self.ys, self.heights, box, cell / 2 - 1e-9)
        self.surface = self.heights.copy()
        """the ground's top at every vertex, boxes and fine heightfields included (ny, nx) [m]"""
        if cfg.boxes:
            for box in self.boxes:
                _raise(self.xs, self.ys, self.surface, box, 0.0)
        else:  # the boxes became heightfield cells
            self.boxes, self.box_tiles = self.boxes[:0], []
        self.fine = [self._fine_block(a, b) for a, b in runs]
        """the finer heightfields of the `fine_types`' columns"""
        for f in self.fine:
            coarse = f.heights[:: f.step, :: f.step][
                : f.rows.stop - f.rows.start, : f.cols.stop - f.cols.start
            ]
            self.surface[f.rows, f.cols] = self.heights[f.rows, f.cols] = coarse
            # the coarse field sinks under the fine one, but for its first vertices, where it meets the neighbours
            # (past its last ones the next tile's own vertices begin)
            inner = slice(f.rows.start + 1, f.rows.stop), slice(f.cols.start + 1, f.cols.stop)
            self.heights[inner] = f.heights.min() - 0.05
        self.sensed = self.surface.copy()
        """the ground as the policy's height map and scan read it (ny, nx) [m]: `surface`, but at a fine
        heightfield's vertices its lowest point within half a coarse cell (with `cfg.sense_min`)"""
        if cfg.sense_min:
            for f in self.fine:
                low = minimum_filter(f.heights, size=f.step + 1, mode="nearest")[:: f.step, :: f.step]
                self.sensed[f.rows, f.cols] = low[: f.rows.stop - f.rows.start, : f.cols.stop - f.cols.start]
        self.centres[..., 2] = self.height_at(self.centres[..., :2].reshape(-1, 2)).reshape(rows, cols)

    def _origin(self, r: int, c: int) -> tuple[float, float]:
        """The corner (least x, least y) of tile (r, c) [m]."""
        half, border, tile = self.size / 2, self.cfg.border_m, self.cfg.tile_m
        return -half[0] + border + r * tile, -half[1] + border + c * tile

    def _draw(self, r: int, c: int, xs: np.ndarray, ys: np.ndarray, heights: np.ndarray) -> list[tuple]:
        """Draw tile (r, c)'s heights into `heights` at vertices `xs` × `ys`; its boxes in grid coordinates."""
        tile = self.cfg.tile_m
        x0, y0 = self._origin(r, c)
        i0, i1 = np.searchsorted(ys, [y0 - 1e-9, y0 + tile - 1e-9])
        j0, j1 = np.searchsorted(xs, [x0 - 1e-9, x0 + tile - 1e-9])
        cx, cy = x0 + tile / 2, y0 + tile / 2
        x, y = np.meshgrid(xs[j0:j1] - cx, ys[i0:i1] - cy)
        d = self.tile_levels[r, c] / max(self.num_levels - 1, 1)
        rng = np.random.default_rng([self.cfg.seed, r, c])
        t = TYPES[self.columns[c]](x, y, d, tile, rng)
        heights[i0:i1, j0:j1] = t.heights
        self.centres[r, c, :2] = cx, cy
        return [(bx + cx, by + cy, lo, hi, hx, hy) for bx, by, lo, hi, hx, hy in t.boxes]

    def _fine_runs(self) -> list[tuple[int, int]]:
        """The runs of adjacent columns [first, last + 1) that a finer heightfield draws."""
        if self.cfg.boxes:
            return []
        runs, c = [], 0
        for fine, group in groupby(self.columns, key=lambda t: t in self.cfg.fine_types):
            n = len(list(group))
            if fine:
                runs.append((c, c + n))
            c += n
        return runs

    def _fine_block(self, first: int, stop: int) -> FineField:
        """Columns [first, stop) of every row drawn at `fine_cell_m`, their boxes raised into the cells."""
        cfg, rows = self.cfg, self.tile_levels.shape[0]
        f = cfg.fine_cell_m
        x0, y0 = self._origin(0, first)
        xs = x0 + f * np.arange(int(round(rows * cfg.tile_m / f)) + 1)
        ys = y0 + f * np.arange(int(round((stop - first) * cfg.tile_m / f)) + 1)
        heights = np.zeros((len(ys), len(xs)))
        for r in range(rows):
            for c in range(first, stop):
                for box in self._draw(r, c, xs, ys, heights):
                    _raise(xs, ys, heights, box, f / 2 - 1e-9)
        step = int(round(cfg.cell_m / f))
        i0, j0 = np.searchsorted(self.ys, y0 - 1e-9), np.searchsorted(self.xs, x0 - 1e-9)
        # the coarse vertices its tiles own: its far edge is the next tile's (or the border's) first vertex
        n_i, n_j = (len(ys) - 1) // step, (len(xs) - 1) // step
        return FineField(heights, xs, ys, step, slice(i0, i0 + n_i), slice(j0, j0 + n_j))

    @staticmethod
    def curriculum(cfg: GridCfg) -> TerrainGrid:
        """The mixed grid the level curriculum trains on: row r is level r in every column."""
        levels = np.repeat(np.arange(cfg.rows)[:, None], cfg.cols, axis=1)
        return TerrainGrid(cfg, cfg.columns(), levels, cfg.rows)

    @staticmethod
    def single(cfg: GridCfg, kind: str, level: int, tiles: int = 5) -> TerrainGrid:
        """`tiles` × `tiles` tiles of one type at one level (an evaluation's ground: a walk off the centre
        tile lands on the same terrain)."""
        check_type(kind)
        if not 0 <= level < cfg.rows:
            raise ValueError(f"terrain level must be in 0..{cfg.rows - 1}, got {level}")
        return TerrainGrid(cfg, [kind] * tiles, np.full((tiles, tiles), level), cfg.rows)

    def height_at(self, xy: np.ndarray, sensed: bool = False) -> np.ndarray:
        """The ground's top under points (..., 2) [m] (nearest vertex; `sensed`: as the policy's height map
        reads it); 0 off the grid."""
        xy = np.asarray(xy, np.float64)
        cell = self.cfg.cell_m
        j = np.rint((xy[..., 0] + self.size[0] / 2) / cell).astype(np.int64)
        i = np.rint((xy[..., 1] + self.size[1] / 2) / cell).astype(np.int64)
        inside = (i >= 0) & (i < len(self.ys)) & (j >= 0) & (j < len(self.xs))
        out = np.zeros(xy.shape[:-1])
        out[inside] = (self.sensed if sensed else self.surface)[i[inside], j[inside]]
        return out

    def on_grid(self, xy: np.ndarray) -> np.ndarray:
        """Whether points (..., 2) lie over the grid's ground."""
        return (np.abs(xy[..., 0]) < self.size[0] / 2) & (np.abs(xy[..., 1]) < self.size[1] / 2)

    def apply(self, spec: mujoco.MjSpec, floor: str = "floor") -> None:
        """Replace the spec's floor with the grid's heightfield and add its boxes, with the floor's contact
        properties."""
        geom = spec.geom(floor)
        if geom is None:
            raise ValueError(f"no floor geom {floor!r} in the robot's MJCF")
        _add_hfield(spec, "terrain", self.heights, self.size)
        geom.type = mujoco.mjtGeom.mjGEOM_HFIELD
        geom.hfieldname = "terrain"
        geom.pos = [0.0, 0.0, float(self.heights.min())]
        for k, f in enumerate(self.fine):
            size = np.array([f.xs[-1] - f.xs[0], f.ys[-1] - f.ys[0]])
            name = _add_hfield(spec, f"terrain_fine{k}", f.heights, size)
            g = spec.worldbody.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_HFIELD, hfieldname=name)
            g.pos = [(f.xs[0] + f.xs[-1]) / 2, (f.ys[0] + f.ys[-1]) / 2, float(f.heights.min())]
            _copy_contact(geom, g)
        # one static body per tile: the broadphase then skips a tile's boxes by its bounding box, where boxes
        # all in the world body cost every collision check a pass over all of them
        bodies: dict[tuple[int, int], mujoco.MjsBody] = {}
        for k, (bx, by, b_lo, b_hi, hx, hy) in enumerate(self.boxes):
            tile = self.box_tiles[k]
            if tile not in bodies:
                bodies[tile] = spec.worldbody.add_body(name=f"terrain_tile{tile[0]}_{tile[1]}")
            g = bodies[tile].add_geom(
                name=f"terrain_box{k}",
                type=mujoco.mjtGeom.mjGEOM_BOX,
                pos=[bx, by, (b_lo + b_hi) / 2],
                size=[hx, hy, max((b_hi - b_lo) / 2, 1e-3)],
            )
            _copy_contact(geom, g)

    def tile_mesh(
        self, row: int, col: int, cell: float = 0.2, margin: float = 0.0
    ) -> tuple[np.ndarray, np.ndarray]:
        """A triangle mesh of a tile's surface (vertices (n, 3) [m], faces (m, 3)) sampled every `cell` [m],
        `margin` [m] beyond its edges: what the page and a recording draw of the ground. It reads `sensed`,
        so a stepping stones' crack narrower than `cell` is drawn (wider than it is) rather than lost."""
        cx, cy = self.centres[row, col, :2]
        half = self.cfg.tile_m / 2 + margin
        ticks = np.arange(-half, half + 1e-9, max(cell, self.cfg.cell_m))
        x, y = np.meshgrid(cx + ticks, cy + ticks)
        z = self.height_at(np.stack([x, y], axis=-1), sensed=True)
        n = len(ticks)
        verts = np.stack([x, y, z], axis=-1).reshape(-1, 3)
        i = np.arange(n - 1)[:, None] * n + np.arange(n - 1)[None, :]
        a, b, c, d = i, i + 1, i + n, i + n + 1
        faces = np.concatenate([np.stack([a, b, d], -1), np.stack([a, d, c], -1)]).reshape(-1, 3)
        return verts.astype(np.float32), faces.astype(np.int32)

    def describe(self) -> dict:
        """The grid as data (a recording or a report keeps it)."""
        return {
            "rows": int(self.tile_levels.shape[0]),
            "columns": self.columns,
            "tile_m": self.cfg.tile_m,
            "border_m": self.cfg.border_m,
            "size_m": self.size.tolist(),
            "num_boxes": int(len(self.boxes)),
        }
