"""The ground on the page, and the curriculum panel.

A grid's whole ground is millions of heightfield cells; a software-WebGL page draws the tiles the shown
worlds stand on instead, each as one mesh sampled every `TILE_CELL_M`, added as worlds reach new tiles.
"""

from __future__ import annotations

import numpy as np
import plotly.graph_objects as go
import viser
from plotly.subplots import make_subplots

from ...core.terrain import TerrainGrid

TILE_CELL_M = 0.1
"""sampling of a drawn tile [m]: the grid's own resolution, so a stair's treads and edges show as they are
(an 8 m tile is 13k triangles)"""
MAX_TILES = 48
"""tiles kept on the page; the oldest unused go first"""
COLOR = (150, 158, 170)


class TerrainView:
    """Meshes of the tiles the shown worlds stand on, added and dropped as they move."""

    def __init__(self, server: viser.ViserServer, grid: TerrainGrid):
        self.server, self.grid = server, grid
        self.handles: dict[tuple[int, int], viser.MeshHandle] = {}
        self.drawn = 0

    def show(self, tiles: np.ndarray | None) -> None:
        if tiles is None:
            return
        want = [tuple(int(x) for x in t) for t in tiles]
        for r, c in dict.fromkeys(want):
            if (r, c) in self.handles:
                continue
            verts, faces = self.grid.tile_mesh(r, c, TILE_CELL_M, margin=TILE_CELL_M)
            self.handles[r, c] = self.server.scene.add_mesh_simple(
                f"/terrain/tile_{r}_{c}", verts, faces, color=COLOR, flat_shading=True
            )
            self.drawn += 1
        if len(self.handles) > MAX_TILES:
            for key in [k for k in self.handles if k not in set(want)][: len(self.handles) - MAX_TILES]:
                self.handles.pop(key).remove()


def curriculum_figure(
    histogram: dict[str, list[int]], iterations: list[float], mean_levels: list[float]
) -> go.Figure:
    """Worlds per level and terrain type (a heat map), and the mean level over training iterations."""
    types = list(histogram)
    z = np.array([histogram[t] for t in types] or [[0.0]], float)
    fig = make_subplots(rows=2, cols=1, row_heights=[0.6, 0.4], vertical_spacing=0.18)
    fig.add_trace(
        go.Heatmap(z=z, x=list(range(z.shape[1])), y=types, colorscale="Blues", showscale=False), row=1, col=1
    )
    fig.add_trace(
        go.Scatter(x=iterations, y=mean_levels, mode="lines", line={"color": "#4363d8"}), row=2, col=1
    )
    fig.update_xaxes(title_text="level", row=1, col=1, dtick=1)
    fig.update_xaxes(title_text="iteration", row=2, col=1)
    fig.update_yaxes(title_text="mean level", row=2, col=1)
    fig.update_layout(height=360, margin={"l": 10, "r": 10, "t": 10, "b": 10}, showlegend=False)
    return fig


def replay_histogram(grid: TerrainGrid, frames) -> dict[str, list[int]]:
    """Shown worlds per level and type over a recording's frames (a replay has no other worlds)."""
    rows = grid.tile_levels.shape[0]
    hist = {t: [0] * rows for t in grid.types}
    last = next((f.tiles for f in reversed(frames) if f.tiles is not None), None)
    for r, c in [] if last is None else last:
        hist[grid.columns[int(c)]][int(r)] += 1
    return hist
