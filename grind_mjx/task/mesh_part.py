"""CAD parts: a mesh file (STL, OBJ or PLY, read with trimesh) as the part's height grid and
taught path (numpy only).

The engines meet every part through a height grid (`grind_mjx.task.surfaces`), so a mesh
becomes one: its upward-facing triangles are rasterised onto a regular xy lattice
(`CellConfig.mesh.grid_step_m`), each node taking the highest face above it. Lattice nodes
that no upward face covers sit at the mount's top; a path must stay off them. The mesh keeps
its own coordinates up to a shift: its xy bounding box's centre goes to the mount's centre
(`surfaces.PART_CENTRE_XY_M`) and its lowest point to the mount's top
(`workpieces.HEIGHTMAP_BASE_Z_M`). Every check names the file and what is wrong.
"""

from __future__ import annotations

import dataclasses
import os
from typing import Tuple

import numpy as np

from grind_mjx.task import surfaces
from grind_mjx.task.part_configs import MeshConfig

MESH_SUFFIXES = (".stl", ".obj", ".ply")
MAX_GRID_CELLS = 1024
"""Largest side of a mesh's height grid (nodes)."""
MAX_FACES = 2_000_000
"""Largest mesh accepted (triangles)."""
PART_SIZE_RANGE_M = (0.005, 2.0)
"""A part's largest xy extent after `unit_m` must lie in this range (m): outside it the unit
is most likely wrong (a file in millimetres read as metres, or the reverse)."""
UPWARD_NORMAL_Z = 0.05
"""A face is upward-facing where its unit normal's z exceeds this (about 87 degrees)."""
PATH_Z_TOLERANCE_M = 0.001
"""A path file's point must lie this close to the surface (m)."""
RASTER_CHUNK = 4_000_000
"""Candidate (face, node) pairs rasterised at once: bounds the memory of a large mesh."""


@dataclasses.dataclass(frozen=True)
class MeshSurface:
    """A mesh part as the engines see it.

    grid_m: (rows along y, columns along x) world z (m); covered: the same shape, whether an
    upward face lies over each node; origin_xy_m, step_xy_m: (2,) world (x, y) of node
    [0, 0] and the spacing (m); extent_xy_m: (2,) the bounding box's size (m);
    vertices_m: (V, 3) the mesh in world coordinates (m), faces: (F, 3), for pictures;
    centre_file: (3,) the file's point (its units) placed at the mount's centre, z its
    lowest point; unit_m as configured.
    """

    grid_m: np.ndarray
    covered: np.ndarray
    origin_xy_m: np.ndarray
    step_xy_m: np.ndarray
    extent_xy_m: np.ndarray
    vertices_m: np.ndarray
    faces: np.ndarray
    centre_file: np.ndarray
    unit_m: float

    def to_world(self, points_file: np.ndarray) -> np.ndarray:
        """Points (N, 3) of the file's frame and units in the world (m)."""
        centre = np.r_[surfaces.PART_CENTRE_XY_M, BASE_Z_M]
        return centre + (np.asarray(points_file, float) - self.centre_file) * self.unit_m


BASE_Z_M = 0.14
"""World z of a mesh part's lowest point: the mount's top, as a height map's lowest value."""


def load_mesh(path: str) -> Tuple[np.ndarray, np.ndarray]:
    """(vertices (V, 3) in the file's units, triangle faces (F, 3)) of a mesh file;
    ValueError naming the file when it will not load."""
    if not os.path.isfile(path):
        raise ValueError(f"mesh.path: no such file {path!r}")
    if not path.lower().endswith(MESH_SUFFIXES):
        raise ValueError(f"mesh.path must end in one of {list(MESH_SUFFIXES)}, got {path!r}")
    import trimesh

    try:
        mesh = trimesh.load(path, force="mesh", process=False)
    except Exception as exc:  # noqa: BLE001 - every unreadable file is the same user error
        raise ValueError(f"mesh.path: {path!r} will not load as a mesh ({type(exc).__name__}: "
                         f"{exc})") from None
    vertices = np.asarray(getattr(mesh, "vertices", np.zeros((0, 3))), float)
    faces = np.asarray(getattr(mesh, "faces", np.zeros((0, 3))), np.int64)
    if len(faces) == 0 or len(vertices) < 3:
        raise ValueError(f"mesh.path: {path!r} will not load as a mesh: it holds no triangles")
    if len(faces) > MAX_FACES:
        raise ValueError(f"mesh.path: {path!r} has {len(faces):,} triangles, more than the "
                         f"{MAX_FACES:,} accepted; decimate it first")
    if not np.all(np.isfinite(vertices)):
        raise ValueError(f"mesh.path: {path!r} has non-finite vertex coordinates")
    return vertices, faces


def mesh_surface(cfg: MeshConfig) -> MeshSurface:
    """The mesh of `cfg` placed on the mount and rasterised to a height grid; ValueError
    naming the file for a mesh whose units look wrong, whose grid would be too large or
    that has no upward-facing surface."""
    vertices, faces = load_mesh(cfg.path)
    low, high = vertices.min(axis=0), vertices.max(axis=0)
    extent = (high - low)[:2] * cfg.unit_m
    lo, hi = PART_SIZE_RANGE_M
    if not lo <= extent.max() <= hi:
        raise ValueError(f"mesh.path: {cfg.path!r} is {extent.max():.4g} m across with mesh."
                         f"unit_m {cfg.unit_m:g}, outside [{lo:g}, {hi:g}] m: the units look "
                         f"wrong (0.001 reads a file in millimetres)")
    cells = np.ceil(extent / cfg.grid_step_m - 1e-9).astype(int) + 1
    if cells.max() > MAX_GRID_CELLS:
        raise ValueError(f"mesh.path: {cfg.path!r} spans {extent.max():.4g} m, "
                         f"{cells.max()} grid nodes at mesh.grid_step_m {cfg.grid_step_m:g} m, "
                         f"more than the {MAX_GRID_CELLS} allowed a side; raise "
                         f"mesh.grid_step_m to at least {extent.max() / (MAX_GRID_CELLS - 1):.4g}")
    centre_file = np.r_[(low + high)[:2] / 2, low[2]]
    world = (np.r_[surfaces.PART_CENTRE_XY_M, BASE_Z_M]
             + (vertices - centre_file) * cfg.unit_m)
    step = extent / (cells - 1)  # the lattice spans the bounding box, at most grid_step_m apart
    origin = np.asarray(surfaces.PART_CENTRE_XY_M) - extent / 2
    grid, covered = rasterise_upward(world, faces, origin, step, (cells[1], cells[0]))
    if not covered.any():
        raise ValueError(f"mesh.path: {cfg.path!r} has no upward-facing surface (no face "
                         f"whose normal points up) to grind")
    grid = np.where(covered, grid, BASE_Z_M)
    if cfg.facet_smoothing:
        grid = smoothed(grid, covered, 0.5 * median_upward_edge_m(world, faces) / step)
    return MeshSurface(grid, covered, origin, step, extent, world, faces, centre_file,
                       cfg.unit_m)


def rasterise_upward(vertices_m, faces, origin_xy_m, step_xy_m, shape):
    """(heights (rows, cols) (m; -inf where uncovered), covered (rows, cols)): the highest
    upward-facing triangle over each node of the lattice of `shape` with node [0, 0] at
    `origin_xy_m` and spacing `step_xy_m` (row index along y)."""
    tri = vertices_m[faces]  # (F, 3, 3)
    normal_z = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    length = np.linalg.norm(normal_z, axis=1)
    up = (length > 0) & (normal_z[:, 2] > UPWARD_NORMAL_Z * np.maximum(length, 1e-300))
    tri = tri[up]
    rows, cols = shape
    heights = np.full(rows * cols, -np.inf)
    # each face's node range, in lattice units
    lo = np.ceil((tri[:, :, :2].min(axis=1) - origin_xy_m) / step_xy_m - 1e-9).astype(int)
    hi = np.floor((tri[:, :, :2].max(axis=1) - origin_xy_m) / step_xy_m + 1e-9).astype(int)
    lo = np.maximum(lo, 0)
    hi = np.minimum(hi, [cols - 1, rows - 1])
    count = np.maximum(hi - lo + 1, 0).prod(axis=1)
    order = np.argsort(count)
    start = 0
    while start < len(order):  # chunks of faces whose candidate nodes fit RASTER_CHUNK
        total = np.cumsum(count[order[start:]])
        stop = start + max(1, int(np.searchsorted(total, RASTER_CHUNK, side="right")))
        _raster_chunk(tri[order[start:stop]], lo[order[start:stop]], hi[order[start:stop]],
                      count[order[start:stop]], origin_xy_m, step_xy_m, cols, heights)
        start = stop
    heights = heights.reshape(rows, cols)
    return heights, np.isfinite(heights)


def median_upward_edge_m(vertices_m, faces) -> float:
    """The median length in xy of the upward-facing faces' edges (m): the facets' size."""
    tri = vertices_m[faces]
    up = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])[:, 2] > 0
    edges = tri[up][:, [1, 2, 0], :2] - tri[up][:, :, :2]
    return float(np.median(np.linalg.norm(edges, axis=-1)))


def smoothed(grid, covered, sigma_cells) -> np.ndarray:
    """`grid` (rows, cols) smoothed by a Gaussian of `sigma_cells` (2,) (x, y, in nodes) over
    its covered nodes alone (a normalised convolution), the uncovered left as they are. Under
    half a node it is left as it is."""
    out = np.where(covered, grid, 0.0)
    weight = covered.astype(float)
    for axis, sigma in ((1, sigma_cells[0]), (0, sigma_cells[1])):
        if sigma < 0.5:
            continue
        reach = int(np.ceil(3.0 * sigma))
        kernel = np.exp(-0.5 * (np.arange(-reach, reach + 1) / sigma) ** 2)
        pad = [(0, 0), (0, 0)]
        pad[axis] = (reach, reach)

        def blur(a):
            padded = np.pad(a, pad)
            return np.apply_along_axis(lambda v: np.convolve(v, kernel, "valid"), axis, padded)

        out, weight = blur(out), blur(weight)
    return np.where(covered, out / np.maximum(weight, 1e-12), grid)


def _raster_chunk(tri, lo, hi, count, origin, step, cols, heights) -> None:
    """Rasterises faces `tri` (n, 3, 3) over their node boxes [lo, hi] (n, 2) into the flat
    `heights`, in place, keeping the highest."""
    if not count.sum():
        return
    face = np.repeat(np.arange(len(tri)), count)
    width = (hi[:, 0] - lo[:, 0] + 1)[face]
    offset = np.arange(len(face)) - np.repeat(np.cumsum(count) - count, count)
    ix = lo[face, 0] + offset % np.maximum(width, 1)
    iy = lo[face, 1] + offset // np.maximum(width, 1)
    px, py = origin[0] + ix * step[0], origin[1] + iy * step[1]
    a, b, c = tri[face, 0], tri[face, 1], tri[face, 2]
    det = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1])
    u = ((px - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (py - a[:, 1])) / det
    v = ((b[:, 0] - a[:, 0]) * (py - a[:, 1]) - (px - a[:, 0]) * (b[:, 1] - a[:, 1])) / det
    inside = (u >= -1e-9) & (v >= -1e-9) & (u + v <= 1 + 1e-9)
    z = a[:, 2] + u * (b[:, 2] - a[:, 2]) + v * (c[:, 2] - a[:, 2])
    np.maximum.at(heights, (iy * cols + ix)[inside], z[inside])


def taught_path_xy(cfg: MeshConfig, surface: MeshSurface) -> np.ndarray:
    """The taught waypoints (N, 2) in world (x, y) (m): mesh.waypoints_xy_m about the part's
    centre, or mesh.path_file's points, whose z must lie on the surface."""
    centre = np.asarray(surfaces.PART_CENTRE_XY_M)
    if cfg.waypoints_xy_m:
        return centre + np.asarray(cfg.waypoints_xy_m, float)
    points = read_path_file(cfg.path_file)
    world = surface.to_world(points)
    for i, (x, y, z) in enumerate(world):
        top = float(grid_height_at(surface, x, y))
        if abs(top - z) > PATH_Z_TOLERANCE_M:
            raise ValueError(f"mesh.path_file: {cfg.path_file!r} point {i} lies "
                             f"{(z - top) * 1e3:+.2f} mm off the surface of {cfg.path!r} "
                             f"(allowed {PATH_Z_TOLERANCE_M * 1e3:g} mm): is it in the "
                             f"mesh's frame and units?")
    return world[:, :2]


def read_path_file(path: str) -> np.ndarray:
    """A CAM path's points (N, 3) from a CSV of x, y, z per row (a header row allowed);
    ValueError naming the file."""
    if not os.path.isfile(path):
        raise ValueError(f"mesh.path_file: no such file {path!r}")
    try:
        rows = np.genfromtxt(path, delimiter=",", dtype=float, comments="#")
    except Exception as exc:  # noqa: BLE001 - every unreadable file is the same user error
        raise ValueError(f"mesh.path_file: {path!r} is not a CSV of numbers ({exc})") from None
    rows = np.atleast_2d(rows)
    rows = rows[~np.all(np.isnan(rows), axis=1)]  # a header row reads as NaNs
    if rows.ndim == 2 and rows.shape[1] == 6:
        raise ValueError(f"mesh.path_file: {path!r} has six columns: a tool axis per point is "
                         f"not read; give x, y, z alone, and the tool's axis with tool_axis "
                         f"('normal' follows the part's normal, tool_lead_deg and "
                         f"tool_tilt_deg lean it)")
    if rows.ndim != 2 or rows.shape[1] != 3 or len(rows) < 2 or not np.all(np.isfinite(rows)):
        raise ValueError(f"mesh.path_file: {path!r} must hold at least two rows of three "
                         f"finite numbers, x, y, z, got an array of shape {rows.shape}")
    return rows


def grid_height_at(surface: MeshSurface, x_m, y_m):
    """The height grid's bilinear height at world (x, y) (m), for the path file's check."""
    fx = (x_m - surface.origin_xy_m[0]) / surface.step_xy_m[0]
    fy = (y_m - surface.origin_xy_m[1]) / surface.step_xy_m[1]
    rows, cols = surface.grid_m.shape
    ix, iy = int(np.clip(np.floor(fx), 0, cols - 2)), int(np.clip(np.floor(fy), 0, rows - 2))
    tx, ty = fx - ix, fy - iy
    g = surface.grid_m
    return ((1 - ty) * ((1 - tx) * g[iy, ix] + tx * g[iy, ix + 1])
            + ty * ((1 - tx) * g[iy + 1, ix] + tx * g[iy + 1, ix + 1]))


def check_path_on_part(cfg: MeshConfig, surface: MeshSurface, waypoints_xy_m: np.ndarray,
                       head_radius_m: float) -> None:
    """ValueError naming the file unless every waypoint lies on the part, a head radius in
    from its bounding box, and an upward face lies under the head all along the path
    (sampled every grid step)."""
    half = surface.extent_xy_m / 2 - head_radius_m
    centre = np.asarray(surfaces.PART_CENTRE_XY_M)
    for i, xy in enumerate(waypoints_xy_m):
        local = xy - centre
        if np.any(np.abs(local) > half):
            raise ValueError(f"mesh: the taught path's point {i} at ({local[0]:.4f}, "
                             f"{local[1]:.4f}) m from the part's centre is off {cfg.path!r}: "
                             f"it must lie within |x| <= {half[0]:.4f} m and |y| <= "
                             f"{half[1]:.4f} m (the part's half extent less the head radius)")
    step = float(surface.step_xy_m.min())
    rows, cols = surface.covered.shape
    reach = int(np.ceil(head_radius_m / step))
    for a, b in zip(waypoints_xy_m[:-1], waypoints_xy_m[1:]):
        n = max(2, int(np.ceil(np.linalg.norm(b - a) / step)) + 1)
        for xy in a + np.linspace(0, 1, n)[:, None] * (b - a):
            ix, iy = np.round((xy - surface.origin_xy_m) / surface.step_xy_m).astype(int)
            box = surface.covered[max(iy - reach, 0):min(iy + reach + 1, rows),
                                  max(ix - reach, 0):min(ix + reach + 1, cols)]
            if not box.all():
                local = xy - centre
                raise ValueError(f"mesh: {cfg.path!r} has no upward-facing surface under the "
                                 f"head at ({local[0]:.4f}, {local[1]:.4f}) m from the "
                                 f"part's centre on the taught path: a hole, an edge or an "
                                 f"overhang within a head radius")


def closed_solid(top, size, cells, offset=(0.0, 0.0, 0.0), base=0.0):
    """A closed triangle mesh (vertices (V, 3), faces (F, 3), in the units of its arguments):
    the surface z = `top(x, y)` over a rectangle of `size` (x, y) centred on the origin,
    sampled on `cells` (nx, ny), with walls down to a flat bottom at z = `base`, the whole
    moved by `offset`; its faces wind outward. For parts given as a formula (the shipped
    CAD part, tests)."""
    nx, ny = cells
    x = np.linspace(-size[0] / 2, size[0] / 2, nx + 1)
    y = np.linspace(-size[1] / 2, size[1] / 2, ny + 1)
    gx, gy = np.meshgrid(x, y)
    top_v = np.stack([gx, gy, top(gx, gy)], -1).reshape(-1, 3)
    bottom_v = np.stack([gx, gy, np.full_like(gx, base)], -1).reshape(-1, 3)
    idx = np.arange((nx + 1) * (ny + 1)).reshape(ny + 1, nx + 1)
    a, b, c, d = idx[:-1, :-1], idx[:-1, 1:], idx[1:, 1:], idx[1:, :-1]
    top_f = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3),
                            np.stack([a, c, d], -1).reshape(-1, 3)])
    n = len(top_v)
    ring = np.concatenate([idx[0, :], idx[1:, -1], idx[-1, -2::-1], idx[-2:0:-1, 0]])
    walls = [f for i, j in zip(ring, np.roll(ring, -1)) for f in ([i, i + n, j], [j, i + n, j + n])]
    faces = np.concatenate([top_f, top_f[:, ::-1] + n, np.array(walls)])
    return np.concatenate([top_v, bottom_v]) + np.asarray(offset, float), faces
