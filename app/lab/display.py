"""What the page draws: a low-poly copy of the robot and a line-grid ground.

Chromium's software WebGL (SwiftShader) shades every vertex and pixel on the CPU, so the scene is sized for
it (measured in headless chromium at 1280×800, 16 robots, with the frame stream at 30 Hz):
- mjviser tessellates a cylinder into 128 triangles and a sphere into 320: 2852 triangles a robot, 46k for
  16. Octagonal prisms and once-subdivided icospheres (728 a robot) rendered the bare scene at 21 fps
  instead of 11-13; hexagonal prisms and icosahedra (392 a robot) gain another 1-2 fps in the full lab.
- viser's grid is a full-screen shader plane: with it the same scene rendered at 15 fps. Thin grid lines
  cost only the pixels they cover (22 fps).
"""

from __future__ import annotations

import mujoco
import numpy as np
import trimesh
import viser

from ...robots import RobotCfg

PRISM_SIDES = 6
"""sides of the prism drawn for a cylinder or capsule"""
SPHERE_SUBDIVISIONS = 0
"""icosphere subdivisions drawn for a sphere (0: an icosahedron, 20 triangles)"""
GROUND_HALF_EXTENT = 30.0
"""the ground grid spans ±this around the origin [m]"""
GROUND_CELL = 1.0
"""ground grid spacing [m]"""

_G = mujoco.mjtGeom


def _low_poly(geom_type: int, size: np.ndarray) -> trimesh.Trimesh | None:
    if geom_type in (_G.mjGEOM_CYLINDER, _G.mjGEOM_CAPSULE):
        return trimesh.creation.cylinder(radius=size[0], height=2.0 * size[1], sections=PRISM_SIDES)
    if geom_type == _G.mjGEOM_SPHERE:
        return trimesh.creation.icosphere(subdivisions=SPHERE_SUBDIVISIONS, radius=size[0])
    return None


def display_model(robot: RobotCfg) -> mujoco.MjModel:
    """The robot as the page draws it: the same bodies and joints, round geoms as low-poly meshes.

    Sites move to a group mjviser hides (it draws group-0 sites even when transparent: 290k invisible
    triangles once); they stay for the trails' kinematics. Planes are dropped: the viewer draws
    `add_ground` instead. Geoms of one shape and size share one mesh, so mjviser batches the four legs
    into one draw call per part, as it does for primitives.
    """
    spec = robot.spec()
    # compiled once as written, for each geom's resolved size and frame (a capsule's fromto, class defaults)
    full = spec.compile()
    planes, meshes = [], set()
    for i, g in enumerate(spec.geoms):
        kind = int(full.geom_type[i])
        if kind == _G.mjGEOM_PLANE:
            planes.append(g)
            continue
        mesh = _low_poly(kind, full.geom_size[i])
        if mesh is None:
            continue
        name = f"_display_{kind}_" + "_".join(f"{x:.5f}" for x in full.geom_size[i])
        if name not in meshes:
            spec.add_mesh(name=name, uservert=mesh.vertices.ravel(), userface=mesh.faces.ravel())
            meshes.add(name)
        g.type, g.meshname = _G.mjGEOM_MESH, name
        g.fromto = [np.nan] * 6
        g.pos, g.quat = full.geom_pos[i], full.geom_quat[i]
    for site in spec.sites:
        site.group = 5
    for g in planes:
        spec.delete(g)
    return spec.compile()


def setup_scene(server: viser.ViserServer, ground: bool = True) -> None:
    """Lights without shadows, no environment map, and the line-grid ground (unless the worlds walk on a
    terrain grid, drawn instead): the live page and exports."""
    # shadows and the environment map cost a software-WebGL page (measured 0.8 → 26 fps, 16 robots)
    server.scene.configure_default_lights(True, cast_shadow=False)
    server.scene.configure_environment_map(None)
    if ground:
        add_ground(server)


def add_ground(server: viser.ViserServer) -> viser.LineSegmentsHandle:
    """A grid of thin lines at z = 0 (one draw call; only the line pixels are shaded)."""
    ticks = np.arange(-GROUND_HALF_EXTENT, GROUND_HALF_EXTENT + 1e-9, GROUND_CELL)
    n, h = len(ticks), GROUND_HALF_EXTENT
    along_x = np.stack(
        [np.stack([np.full(n, -h), ticks, np.zeros(n)], 1), np.stack([np.full(n, h), ticks, np.zeros(n)], 1)],
        axis=1,
    )
    along_y = along_x[:, :, [1, 0, 2]]
    return server.scene.add_line_segments(
        "/ground",
        np.concatenate([along_x, along_y]).astype(np.float32),
        (185, 188, 195),
        thickness=1.0,
        thickness_units="screen",
    )
