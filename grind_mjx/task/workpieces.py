"""Workpieces as data: each part's height grid and taught path (numpy only).

Every part lives in one MuJoCo scene (assets/cell.xml) and differs only in data
(`grind_mjx.task.surfaces`): a height grid in world z on a regular xy lattice and, for procedural
parts, relief drawn per episode. The parts:
  * "planar": a flat face at z = 0.15 m;
  * "curved": a cylinder of radius 0.15 m, axis along y, crest at x = 0.5 m, z = 0.15 m,
    sampled every 1 mm along x;
  * "ridge": a steep ridge along x, a 40 mm radius crest at y = 0 m, z = 0.15 m, whose
    flanks run on straight at 50 degrees; its path crosses it along y, the part's normal
    sweeping about +-42 degrees in an episode;
  * "mesh": a CAD part (`grind_mjx.task.mesh_part`), its lowest point at z = 0.14 m;
  * "heightmap": a user's height map (`.npy` or grayscale PNG), its lowest value at z = 0.14 m;
  * "procedural": a flat base at z = 0.15 m with random relief every episode.

The taught path is a handful of waypoints joined by straight segments, as a teach pendant gives
them. A waypoint is the TCP position at which the head just touches the undeformed surface, so
on a curved part the chord between two waypoints runs below the surface by its sagitta.
"""

from __future__ import annotations

import dataclasses
import math
import os
from typing import Sequence

import numpy as np

from grind_mjx.task import mesh_part, surfaces
from grind_mjx.task.config import WORKPIECES, CellConfig, HeightmapConfig

SURFACE_Z_M = 0.15
"""World z of the planar face, the curved crest and a procedural part's base (m)."""
HEIGHTMAP_BASE_Z_M = 0.14
"""World z of a height map's lowest value (m)."""
CURVED_RADIUS_M = 0.15
CURVED_GRID_STEP_M = 0.001
PART_HALF_EXTENT_XY_M = (0.1, 0.06)
"""Half size of the built-in parts' grids (m)."""
HEIGHTMAP_MAX_CELLS = 1024
"""Largest height-map side accepted (cells)."""

# Taught paths (world x, y in m) and where along them (m) an episode starts.
PLANAR_WAYPOINTS_XY_M = ((0.46, -0.02), (0.50, 0.02), (0.54, -0.02))
CURVED_WAYPOINTS_XY_M = ((0.43, 0.0), (0.50, 0.0), (0.57, 0.0))
CURVED_START_ARC_M = 0.03
RIDGE_RADIUS_M = 0.04
RIDGE_FLANK_DEG = 50.0
"""The ridge's flanks leave its crest's circle at this slope and run on straight."""
RIDGE_PATH_DEG = 45.0
"""The ridge's taught path runs over the crest between the points where the head's centre
sits at +-this angle on it."""
RIDGE_WAYPOINT_STEP_M = 0.0015
"""Spacing of the ridge's waypoints along x: a CAM path's density, whose chords lie within
5 um of the surface."""


@dataclasses.dataclass(frozen=True)
class Part:
    """One workpiece as data.

    Attributes:
      name: "planar", "curved", "heightmap" or "procedural".
      grid_m: (rows along y, columns along x) world z of the undeformed surface (m).
      origin_xy_m: (2,) world (x, y) of grid_m[0, 0] (m); step_xy_m: (2,) lattice spacing (m).
      waypoints_xy_m: (N, 2) taught waypoints, world (x, y) (m); their z is taken from the
        surface (`surfaces.touch_tcp_z`) per episode.
      start_arc_m: arc length along the path at which an episode starts (m).
      procedural: whether each episode draws its own relief on top of the grid.
    """

    name: str
    grid_m: np.ndarray
    origin_xy_m: np.ndarray
    step_xy_m: np.ndarray
    waypoints_xy_m: np.ndarray
    start_arc_m: float
    procedural: bool = False
    mesh: object = None
    """For a CAD part, its `mesh_part.MeshSurface` (the mesh for pictures); else None."""


def build_part(name: str, cfg: CellConfig, head_radius_m: float) -> Part:
    """The part named `name` (see the module docstring); ValueError on a bad height map."""
    if name == "heightmap":
        return _heightmap_part(cfg.heightmap, head_radius_m)
    if name == "procedural":
        return _procedural_part(cfg)
    if name == "mesh":
        return _mesh_part(cfg, head_radius_m)
    if name == "ridge":
        return _ridge_part(cfg, head_radius_m)
    half_x, half_y = PART_HALF_EXTENT_XY_M
    if name == "planar":
        grid = np.full((2, 2), SURFACE_Z_M)
        xy, start = PLANAR_WAYPOINTS_XY_M, 0.0
    elif name == "curved":
        x = np.arange(-half_x, half_x + 1e-9, CURVED_GRID_STEP_M)
        crest = SURFACE_Z_M - CURVED_RADIUS_M + np.sqrt(CURVED_RADIUS_M**2 - x**2)
        grid = np.tile(crest, (2, 1))  # constant along y
        xy, start = CURVED_WAYPOINTS_XY_M, CURVED_START_ARC_M
    else:
        raise ValueError(f"workpiece must be one of {list(WORKPIECES)}, got {name!r}")
    return _on_extent(name, grid, 2 * half_x, 2 * half_y, np.asarray(xy, float), start)


def _on_extent(name, grid, extent_x_m, extent_y_m, waypoints_xy_m, start_arc_m,
               procedural=False) -> Part:
    rows, cols = grid.shape
    origin = np.asarray(surfaces.PART_CENTRE_XY_M) - [extent_x_m / 2, extent_y_m / 2]
    step = np.array([extent_x_m / (cols - 1), extent_y_m / (rows - 1)])
    return Part(name, grid, origin, step, waypoints_xy_m, start_arc_m, procedural)


def ridge_profile_z(x_m: np.ndarray) -> np.ndarray:
    """The ridge's height (m) at x (m) from its crest: a circle of RIDGE_RADIUS_M, then
    straight flanks at RIDGE_FLANK_DEG, tangent to it."""
    r, flank = RIDGE_RADIUS_M, np.radians(RIDGE_FLANK_DEG)
    x_flank = r * np.sin(flank)
    ax = np.abs(x_m)
    circle = SURFACE_Z_M - r + np.sqrt(np.maximum(r**2 - np.minimum(ax, x_flank)**2, 0.0))
    return circle - np.tan(flank) * np.maximum(ax - x_flank, 0.0)


def _ridge_part(cfg: CellConfig, head_radius_m: float) -> Part:
    half_x, half_y = PART_HALF_EXTENT_XY_M
    y = np.arange(-half_y, half_y + 1e-9, CURVED_GRID_STEP_M)
    grid = np.tile(ridge_profile_z(y)[:, None], (1, 2))  # constant along x
    # The head's centre runs on a circle of the crest's radius plus its own over the crest;
    # the waypoints' y reach +-RIDGE_PATH_DEG on it, and the episode starts where its travel
    # is centred on the crest.
    centre_radius = RIDGE_RADIUS_M + head_radius_m
    reach_y = centre_radius * np.sin(np.radians(RIDGE_PATH_DEG))
    ys = np.linspace(-reach_y, reach_y, int(np.ceil(2 * reach_y / RIDGE_WAYPOINT_STEP_M)) + 1)
    angle = np.arcsin(ys / centre_radius)
    centres = centre_radius * np.stack([np.sin(angle), np.cos(angle)], axis=1)
    length = float(np.sum(np.linalg.norm(np.diff(centres, axis=0), axis=1)))
    xy = np.stack([np.full(len(ys), surfaces.PART_CENTRE_XY_M[0]),
                   surfaces.PART_CENTRE_XY_M[1] + ys], axis=1)
    return _on_extent("ridge", grid, 2 * half_x, 2 * half_y, xy,
                      max(0.0, (length - cfg.episode_travel_m) / 2))


def _mesh_part(cfg: CellConfig, head_radius_m: float) -> Part:
    surface = mesh_part.mesh_surface(cfg.mesh)
    xy = mesh_part.taught_path_xy(cfg.mesh, surface)
    mesh_part.check_path_on_part(cfg.mesh, surface, xy, head_radius_m)
    return Part("mesh", surface.grid_m, surface.origin_xy_m, surface.step_xy_m, xy, 0.0,
                mesh=surface)


def _procedural_part(cfg: CellConfig) -> Part:
    validate_procedural_parts(cfg)
    pc = cfg.procedural
    travel = cfg.episode_travel_m
    xy = surfaces.procedural_path(np.asarray(surfaces.PART_CENTRE_XY_M), procedural_swing_m(cfg),
                                  pc.min_radius_m, travel, np)
    length = float(xy[-1, 0] - xy[0, 0])
    return _on_extent("procedural", np.full((2, 2), SURFACE_Z_M), pc.extent_x_m, pc.extent_y_m,
                      xy, (length - travel) / 2, procedural=True)


ARM_COMPLIANCE_FACTOR = 1.1
"""How much more chord error a given force swing needs with the arm's own compliance in series
with the part: 1 + k_nominal / k_arm, bounded for nominal stiffnesses up to a tenth of the arm's
TCP stiffness (`CellConstants.arm_tcp_stiffness_n_per_m`: 48 kN/m for the Panda-like arm,
29 kN/m for the UR5e-class one)."""


def procedural_swing_m(cfg: CellConfig) -> float:
    """Amplitude of a procedural part's path wave (m): `surfaces.SWING_MARGIN` x the chord
    error that swings the force by min_swing_fraction x target_force_n at the nominal
    stiffness, with the arm's compliance in series (`ARM_COMPLIANCE_FACTOR`)."""
    return (surfaces.SWING_MARGIN * ARM_COMPLIANCE_FACTOR * cfg.procedural.min_swing_fraction
            * cfg.target_force_n / cfg.stiffness_nominal_n_per_m)


def validate_procedural_parts(cfg: CellConfig) -> None:
    """Checks that the procedural limits can give the swing asked for (a cell with a
    procedural part needs this): ValueError naming the field."""
    pc = cfg.procedural
    swing = procedural_swing_m(cfg)
    least = 3.0 * swing  # the largest path wave's 2 x 1.3 x amplitude, and room for more
    if pc.max_relief_m < least:
        raise ValueError(
            f"procedural.max_relief_m ({pc.max_relief_m} m) must be at least 3 x the path "
            f"wave's least amplitude ({swing:.4f} m, set by procedural.min_swing_fraction x "
            f"target_force_n / stiffness_nominal_n_per_m): raise it to {least:.4f} m or "
            f"lower min_swing_fraction")
    half_wave = math.pi / surfaces.path_wave_number(swing, pc.min_radius_m)
    travel = cfg.episode_travel_m
    if half_wave > travel:
        raise ValueError(
            f"procedural.min_radius_m ({pc.min_radius_m} m) makes the path wave's chords "
            f"{half_wave:.3f} m long, longer than an episode's travel ({travel:.3f} m), "
            f"so an episode might see no swing; lower procedural.min_radius_m or "
            f"procedural.min_swing_fraction")


def stack_parts(parts: Sequence[Part]):
    """(SurfaceBank, waypoints_xy (P, W, 2), start_arc (P,), procedural (P,)) of parts,
    grids padded to one shape by repeating their edges and paths to W waypoints by repeating
    their last one."""
    rows = max(p.grid_m.shape[0] for p in parts)
    cols = max(p.grid_m.shape[1] for p in parts)
    width = max(len(p.waypoints_xy_m) for p in parts)
    grids = np.stack([np.pad(p.grid_m, ((0, rows - p.grid_m.shape[0]),
                                        (0, cols - p.grid_m.shape[1])), mode="edge")
                      for p in parts])
    bank = surfaces.SurfaceBank(
        grids_m=grids, origin_xy_m=np.stack([p.origin_xy_m for p in parts]),
        step_xy_m=np.stack([p.step_xy_m for p in parts]),
        size_xy=np.array([[p.grid_m.shape[1], p.grid_m.shape[0]] for p in parts], float))
    waypoints = np.stack([np.pad(p.waypoints_xy_m, ((0, width - len(p.waypoints_xy_m)), (0, 0)),
                                 mode="edge") for p in parts])
    return (bank, waypoints, np.array([p.start_arc_m for p in parts]),
            np.array([float(p.procedural) for p in parts]))


# ---------------------------------------------------------------------------------------------
# HEIGHT MAPS


def read_heightmap(path: str) -> np.ndarray:
    """Reads a 2-D `.npy` array or a grayscale PNG as float64; raises ValueError naming the field."""
    if not os.path.isfile(path):
        raise ValueError(f"heightmap.path: no such file {path!r}")
    if path.lower().endswith(".npy"):
        try:
            arr = np.load(path, allow_pickle=False)
        except Exception as exc:  # noqa: BLE001 - any unreadable file is the same user error
            raise ValueError(f"heightmap.path: {path!r} is not a readable .npy array ({exc})")
    elif path.lower().endswith(".png"):
        import matplotlib.image

        arr = matplotlib.image.imread(path)
        if arr.ndim == 3:  # grayscale stored as RGB(A): all colour channels must agree
            if not np.allclose(arr[..., 0], arr[..., 1]) or not np.allclose(arr[..., 0], arr[..., 2]):
                raise ValueError(f"heightmap.path: {path!r} is a colour PNG; give a grayscale one")
            arr = arr[..., 0]
    else:
        raise ValueError(f"heightmap.path must end in .npy or .png, got {path!r}")
    arr = np.asarray(arr, dtype=np.float64)
    if arr.ndim != 2 or min(arr.shape) < 2 or max(arr.shape) > HEIGHTMAP_MAX_CELLS:
        raise ValueError(f"heightmap.path: the map must be a 2-D array with each side in "
                         f"[2, {HEIGHTMAP_MAX_CELLS}], got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"heightmap.path: the map holds {int(np.sum(~np.isfinite(arr)))} "
                         "non-finite values (NaN or inf); all must be finite")
    return arr


def _heightmap_part(hm: HeightmapConfig, head_radius_m: float) -> Part:
    raw = read_heightmap(hm.path)
    span = raw.max() - raw.min()
    unit = (raw - raw.min()) / span if span > 0 else np.zeros_like(raw)
    half_x, half_y = hm.extent_x_m / 2, hm.extent_y_m / 2
    local_xy = np.asarray(hm.waypoints_xy_m, dtype=np.float64)
    # The head must stay on the part: a waypoint within one head radius of the edge would have
    # the sphere hang over it, where the taught contact point is not on the surface.
    margin = head_radius_m
    for i, (x, y) in enumerate(local_xy):
        if abs(x) > half_x - margin or abs(y) > half_y - margin:
            raise ValueError(
                f"heightmap.waypoints_xy_m[{i}] = ({x}, {y}) is off the surface: each waypoint must "
                f"lie within |x| <= {half_x - margin:.4f} m and |y| <= {half_y - margin:.4f} m "
                f"(the part's half extent less the head radius {margin} m)")
    heights = HEIGHTMAP_BASE_Z_M + unit * hm.height_range_m
    return _on_extent("heightmap", heights, hm.extent_x_m, hm.extent_y_m,
                      np.asarray(surfaces.PART_CENTRE_XY_M) + local_xy, 0.0)
