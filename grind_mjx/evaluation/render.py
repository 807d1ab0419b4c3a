"""Offscreen pictures of the cell, with the part's surface and its taught path (optional:
needs OpenGL through EGL or OSMesa).

    python -m grind_mjx.evaluation.render [--workpiece curved] [--seed 0] [--out docs/cell.png]
    python -m grind_mjx.evaluation.render --policy runs/<run>/policy.npz --workpiece heightmap

Every part is data (a height grid, plus per-episode relief on a procedural part), and the
model holds only the small contact plate that follows the surface under the head. So the
picture draws the part itself: patches that tile its surface, coloured by height, and the
taught path's chords as a line. `--seed` picks the episode (a procedural part's relief, the
start offset); `--policy` takes the cell config a policy was trained on, so a user's own map
is drawn as that run saw it.

Install the optional extra with `pip install -e ".[render]"` and a Mesa OpenGL
(`apt-get install libegl1 libosmesa6`); pick the backend with MUJOCO_GL=egl or osmesa. Where
no OpenGL is available the command says so and exits with code 3, drawing nothing.
"""

from __future__ import annotations

import argparse
import os
import sys
from typing import Optional

import numpy as np

PATCH_SPACING_M = 0.004
"""Side of the patches that tile a part's surface in the picture (m)."""
MAX_PATCHES_PER_SIDE = 80
"""At most this many patches along either side (a large part gets larger patches)."""
PATCH_THICKNESS_M = 0.002
PATH_WIDTH_M = 0.0012
"""Radius of the capsules that draw the taught path's chords (m)."""


def surface_patches(cell, params, spacing_m: float = PATCH_SPACING_M):
    """Patches tiling the undeformed surface of an episode's part (numpy).

    Returns (centres (N, 3) m, unit normals (N, 3), heights (N,) m, half sides (2,) m): each
    patch is a square of the part's lattice, centred on the surface and tilted to its normal.
    """
    from grind_mjx.task import surfaces

    part = cell.parts[int(params.part)]
    rows, cols = part.grid_m.shape
    lo = np.asarray(part.origin_xy_m, float)
    hi = lo + np.asarray(part.step_xy_m, float) * (np.array([cols, rows]) - 1)
    counts = np.clip(np.ceil((hi - lo) / spacing_m).astype(int), 2, MAX_PATCHES_PER_SIDE)
    half = (hi - lo) / counts / 2
    xs = lo[0] + half[0] * (2 * np.arange(counts[0]) + 1)
    ys = lo[1] + half[1] * (2 * np.arange(counts[1]) + 1)
    x, y = (a.ravel() for a in np.meshgrid(xs, ys))
    relief = params.relief if params.relief is not None else surfaces.zero_relief(np)
    h, hx, hy = surfaces.height(cell.consts.bank, np.full(x.shape, int(params.part)),
                                np.asarray(relief, float)[None], x, y, np)
    normals = surfaces.normal_from_slopes(hx, hy, np)
    return np.stack([x, y, h], axis=1), normals, h, half


def _add_geom(scene, geom_type, size, pos, mat, rgba) -> None:
    import mujoco

    if scene.ngeom >= scene.maxgeom:
        raise RuntimeError(f"the scene holds at most {scene.maxgeom} geoms")
    mujoco.mjv_initGeom(scene.geoms[scene.ngeom], geom_type, np.asarray(size, float),
                        np.asarray(pos, float), np.asarray(mat, float).ravel(),
                        np.asarray(rgba, np.float32))
    scene.ngeom += 1


def _height_colours(heights):
    import matplotlib

    span = float(np.ptp(heights))
    shade = (heights - heights.min()) / span if span > 1e-6 else np.full(heights.shape, 0.5)
    return matplotlib.colormaps["viridis"](0.15 + 0.7 * shade)


def draw_mesh(scene, mesh) -> None:
    """Adds a CAD part's mesh (`mesh_part.MeshSurface`, world metres) to an MjvScene as its
    triangles, coloured by height: the part as its file has it, not its height grid."""
    import mujoco

    tri = mesh.vertices_m[mesh.faces]  # (F, 3, 3)
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    normal = np.cross(e1, e2)
    keep = np.linalg.norm(normal, axis=1) > 1e-12
    colours = _height_colours(tri[:, :, 2].mean(axis=1))
    for a, u, v, n, rgba in zip(tri[keep, 0], e1[keep], e2[keep], normal[keep], colours[keep]):
        lu, lv = np.linalg.norm(u), np.linalg.norm(v)
        # a triangle geom spans (0, 0, 0), size[0] along mat's x and size[1] along its y
        mat = np.stack([u / lu, v / lv, n / np.linalg.norm(n)], axis=1)
        _add_geom(scene, mujoco.mjtGeom.mjGEOM_TRIANGLE, [lu, lv, 0.0], a, mat, rgba)


def draw_part(scene, cell, params) -> None:
    """Adds the episode's part (a CAD part's mesh, or surface patches coloured by height) and
    its taught path (a red line along the chords, at the height of the head's lowest point)
    to an MjvScene."""
    import mujoco

    from grind_mjx import control
    from grind_mjx.task import surfaces

    mesh = cell.parts[int(params.part)].mesh
    if mesh is not None:
        draw_mesh(scene, mesh)
    else:
        centres, normals, heights, half = surface_patches(cell, params)
        quats = surfaces.plate_quaternion(normals, np)
        mat = np.zeros(9)
        for centre, normal, quat, rgba in zip(centres, normals, quats,
                                              _height_colours(heights)):
            mujoco.mju_quat2Mat(mat, quat)
            _add_geom(scene, mujoco.mjtGeom.mjGEOM_BOX,
                      [half[0], half[1], PATCH_THICKNESS_M / 2],
                      centre - normal * PATCH_THICKNESS_M / 2, mat, rgba)
    waypoints = np.asarray(control.episode_path(
        cell.consts, control.as_params(params, np, np.float64), np).waypoints_m)
    for a, b in zip(waypoints[:-1], waypoints[1:]):
        _add_geom(scene, mujoco.mjtGeom.mjGEOM_CAPSULE, [PATH_WIDTH_M, 0, 0], a, np.eye(3),
                  [0.9, 0.15, 0.1, 1.0])
        mujoco.mjv_connector(scene.geoms[scene.ngeom - 1], mujoco.mjtGeom.mjGEOM_CAPSULE,
                             PATH_WIDTH_M, a, b)


def render_cell(workpiece: str, out_png: str, cfg=None, seed: int = 0, width: int = 640,
                height: int = 480) -> None:
    """Draws the cell on `workpiece` (a part of `cfg`, default the defaults) to a PNG: one
    episode of the "evaluation" stream (`seed`), 60 control periods into it with dz = 0."""
    import matplotlib.image
    import mujoco

    from grind_mjx.control import streams
    from grind_mjx.twin.cell import Cell
    from grind_mjx.twin.twin import Twin

    cell = Cell.build(workpiece, cfg)
    params = streams.episode_set(cell, 1, "evaluation", seed)[0]
    twin = Twin(cell, seed=seed)
    twin.rollout(params, np.zeros(60))
    cam = mujoco.MjvCamera()
    cam.lookat[:] = twin.data.site_xpos[cell.ids.tcp_site] + np.array([-0.05, 0.0, 0.1])
    cam.distance, cam.azimuth, cam.elevation = 0.75, 135.0, -25.0
    opt = mujoco.MjvOption()
    opt.geomgroup[:] = 1
    with mujoco.Renderer(twin.model, height, width, max_geom=20000) as renderer:
        renderer.update_scene(twin.data, camera=cam, scene_option=opt)
        draw_part(renderer.scene, cell, params)
        # the many small patches speckle the floor's shadow map; the picture is of geometry
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        pixels = renderer.render()
    matplotlib.image.imsave(out_png, pixels)


def _config_of_policy(policy_path: Optional[str]):
    if not policy_path:
        return None, None
    from grind_mjx import policy_io
    from grind_mjx.evaluation import policy_config

    policy = policy_io.load(policy_path)
    return (policy_config.saved_env_config(policy),
            policy_config.trained_ppo_config(policy).workpieces)


def main(argv=None) -> int:
    from grind_mjx.task.config import WORKPIECES

    parser = argparse.ArgumentParser(
        description="Render the grinding cell, its part and the taught path to a PNG.")
    parser.add_argument("--workpiece", default=None, choices=list(WORKPIECES),
                        help="the part (default: curved, or a policy's first part)")
    parser.add_argument("--policy", default=None,
                        help="a policy.npz: draw its part as it was trained (its cell config)")
    parser.add_argument("--seed", type=int, default=0,
                        help="which episode: a procedural part's relief and the start offset")
    parser.add_argument("--out", default="docs/cell.png")
    args = parser.parse_args(argv)
    try:
        cfg, parts = _config_of_policy(args.policy)
    except (OSError, ValueError, KeyError) as exc:
        parser.exit(2, f"error: --policy {args.policy!r}: {exc}\n")
    workpiece = args.workpiece or (parts[0] if parts else "curved")
    if args.seed < 0:
        parser.exit(2, f"error: --seed must be a non-negative integer, got {args.seed}\n")
    if workpiece == "heightmap" and not (cfg and cfg.heightmap.path):
        parser.exit(2, "error: --workpiece heightmap needs --policy of a run trained on a "
                       "height map (its map and extent)\n")
    if workpiece == "mesh" and not (cfg and cfg.mesh.path):
        parser.exit(2, "error: --workpiece mesh needs --policy of a run trained on a CAD "
                       "part (its mesh and path)\n")
    os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        import mujoco

        mujoco.GLContext(8, 8).free()  # fails here, before any work, where there is no GL
    except Exception as exc:  # noqa: BLE001 - any GL failure means: no OpenGL here
        print(f"no OpenGL context could be made ({type(exc).__name__}: {exc}); install Mesa "
              f"(apt-get install libegl1 libosmesa6) and set MUJOCO_GL=egl or osmesa. "
              f"Nothing was drawn.", file=sys.stderr)
        return 3
    render_cell(workpiece, args.out, cfg, args.seed)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
