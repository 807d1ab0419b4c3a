"""Workpieces: their MJCF models, their surfaces and their taught paths (numpy and MuJoCo only).

A workpiece is a spring-mounted body under the arm. Its geometry is one of
  * "planar": a box (assets/planar.xml);
  * "curved": a cylinder (a long capsule, axis along y; assets/curved.xml), collided
    analytically by both engines;
  * "heightmap": a user's height map as a MuJoCo height field (built with `mujoco.MjSpec`).

Every dimension (surface height, cylinder radius, head radius, mount mass) is read from the
compiled model (`Geometry`), so the XML is the one place where it is written.

The taught path is a handful of waypoints joined by straight segments, as a teach pendant gives
them. A waypoint is the TCP position at which the head just touches the undeformed surface, so
on a curved part the chord between two waypoints runs below the surface by its sagitta.
"""

from __future__ import annotations

import dataclasses
import os
from typing import Tuple

import mujoco
import numpy as np

from grind_mjx import constants
from grind_mjx.config import CellConfig, HeightmapConfig

ASSETS_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "assets")

MOUNT_XY_M = np.array([0.5, 0.0])
"""World (x, y) of the workpiece mount, under the arm's reach (m)."""
HEIGHTMAP_MAX_CELLS = 256
"""Largest height-map side accepted (cells); larger maps make MJX's height-field collider slow."""

# Taught paths (world x, y in m) and where along them (m) an episode starts.
PLANAR_WAYPOINTS_XY_M = ((0.46, -0.02), (0.50, 0.02), (0.54, -0.02))
CURVED_WAYPOINTS_XY_M = ((0.43, 0.0), (0.50, 0.0), (0.57, 0.0))
CURVED_START_ARC_M = 0.03


@dataclasses.dataclass(frozen=True)
class Geometry:
    """Dimensions of a compiled cell, read from the model at its reference posture (m, kg).

    Attributes:
      surface_z_m: world z of the undeformed contact surface's top: the planar face, the
        curved crest, or a height map's lowest value.
      curved_radius_m: radius of the curved part's cylinder (0 for the others).
      head_radius_m: radius of the grinding head's collision sphere; the TCP is its lowest point.
      mount_mass_kg: mass of the spring-mounted workpiece body.
    """

    surface_z_m: float
    curved_radius_m: float
    head_radius_m: float
    mount_mass_kg: float

    @classmethod
    def of(cls, model: mujoco.MjModel, workpiece: str) -> "Geometry":
        data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, data)
        surface = model.geom(constants.WORKPIECE_GEOM).id
        centre_z, size = float(data.geom_xpos[surface][2]), model.geom_size[surface]
        radius = 0.0
        if workpiece == "planar":  # a box: half sizes
            top = centre_z + float(size[2])
        elif workpiece == "curved":  # a capsule lying along y: its radius is size[0]
            radius = float(size[0])
            top = centre_z + radius
        else:  # a height field: elevations run upwards from the geom's frame
            top = centre_z
        return cls(surface_z_m=top, curved_radius_m=radius,
                   head_radius_m=float(model.geom_size[model.geom(constants.HEAD_GEOM).id][0]),
                   mount_mass_kg=float(model.body_mass[model.body(constants.WORKPIECE_BODY).id]))


@dataclasses.dataclass(frozen=True)
class Workpiece:
    """A compiled workpiece scene and its taught path.

    Attributes:
      name: "planar", "curved" or "heightmap".
      model: the compiled `mujoco.MjModel` of the whole cell.
      waypoints_m: (N, 3) taught TCP waypoints in the world frame (m).
      start_arc_m: arc length along the path at which an episode starts (m).
      geometry: its dimensions, read from `model`.
      heights_m: (nrow, ncol) surface heights for a height map (m, world z), else None.
    """

    name: str
    model: mujoco.MjModel
    waypoints_m: np.ndarray
    start_arc_m: float
    geometry: Geometry
    heights_m: np.ndarray | None = None
    extent_m: Tuple[float, float] = (0.0, 0.0)

    def touch_tcp_z(self, x_m: float, y_m: float) -> float:
        """World z of the TCP when the head just touches the undeformed surface above (x, y) (m)."""
        g = self.geometry
        if self.name == "planar":
            return g.surface_z_m
        if self.name == "curved":
            axis_z = g.surface_z_m - g.curved_radius_m
            dx = x_m - MOUNT_XY_M[0]
            reach = g.curved_radius_m + g.head_radius_m
            return axis_z + float(np.sqrt(max(reach**2 - dx**2, 0.0))) - g.head_radius_m
        return _sphere_rest_z_on_grid(self.heights_m, self.extent_m, x_m, y_m, g.head_radius_m)


def load(cfg: CellConfig) -> Workpiece:
    """Builds the workpiece scene named by `cfg.workpiece`; raises ValueError on a bad height map."""
    if cfg.workpiece == "heightmap":
        return _heightmap_workpiece(cfg.heightmap, cfg)
    model = mujoco.MjModel.from_xml_path(os.path.join(ASSETS_DIR, f"{cfg.workpiece}.xml"))
    model.opt.timestep = cfg.physics_timestep_s
    if cfg.workpiece == "planar":
        xy, start = PLANAR_WAYPOINTS_XY_M, 0.0
    else:
        xy, start = CURVED_WAYPOINTS_XY_M, CURVED_START_ARC_M
    wp = Workpiece(cfg.workpiece, model, np.zeros((len(xy), 3)), start,
                   Geometry.of(model, cfg.workpiece))
    return dataclasses.replace(wp, waypoints_m=_waypoints_on_surface(wp, xy))


def _waypoints_on_surface(wp: Workpiece, xy: Tuple[Tuple[float, float], ...]) -> np.ndarray:
    return np.array([[x, y, wp.touch_tcp_z(x, y)] for x, y in xy])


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


def _heightmap_workpiece(hm: HeightmapConfig, cfg: CellConfig) -> Workpiece:
    raw = read_heightmap(hm.path)
    span = raw.max() - raw.min()
    unit = (raw - raw.min()) / span if span > 0 else np.zeros_like(raw)
    half_x, half_y = hm.extent_x_m / 2, hm.extent_y_m / 2
    spec = mujoco.MjSpec.from_file(os.path.join(ASSETS_DIR, "heightmap.xml"))
    hfield = spec.hfield(constants.HFIELD)
    hfield.nrow, hfield.ncol = unit.shape
    # size: x half extent, y half extent, elevation range, base thickness (m).
    hfield.size = [half_x, half_y, max(hm.height_range_m, 1e-6), 0.02]
    hfield.userdata = unit.astype(np.float32).ravel().tolist()
    model = spec.compile()
    model.opt.timestep = cfg.physics_timestep_s
    geometry = Geometry.of(model, "heightmap")

    local_xy = np.asarray(hm.waypoints_xy_m, dtype=np.float64)
    # The head must stay on the part: a waypoint within one head radius of the edge would have
    # the sphere hang over it, where the taught contact point is not on the surface.
    margin = geometry.head_radius_m
    for i, (x, y) in enumerate(local_xy):
        if abs(x) > half_x - margin or abs(y) > half_y - margin:
            raise ValueError(
                f"heightmap.waypoints_xy_m[{i}] = ({x}, {y}) is off the surface: each waypoint must "
                f"lie within |x| <= {half_x - margin:.4f} m and |y| <= {half_y - margin:.4f} m "
                f"(the part's half extent less the head radius {margin} m)")
    heights = geometry.surface_z_m + unit * hm.height_range_m
    wp = Workpiece("heightmap", model, np.zeros((len(local_xy), 3)), 0.0, geometry, heights,
                   (hm.extent_x_m, hm.extent_y_m))
    world_xy = [tuple(MOUNT_XY_M + p) for p in local_xy]
    return dataclasses.replace(wp, waypoints_m=_waypoints_on_surface(wp, world_xy))


def _sphere_rest_z_on_grid(heights: np.ndarray, extent: Tuple[float, float], x_m: float,
                           y_m: float, r: float) -> float:
    """TCP z at which the head sphere rests on a height grid centred at the mount (m).

    The sphere touches the highest grid point under it: for each grid vertex within the head
    radius r (m), the sphere centre must be r-sqrt(r^2-d^2) higher than the bottom, d its lateral
    distance.
    """
    nrow, ncol = heights.shape
    xs = MOUNT_XY_M[0] + np.linspace(-extent[0] / 2, extent[0] / 2, ncol)
    ys = MOUNT_XY_M[1] + np.linspace(-extent[1] / 2, extent[1] / 2, nrow)
    gx, gy = np.meshgrid(xs, ys)
    d2 = (gx - x_m) ** 2 + (gy - y_m) ** 2
    under = d2 < r**2
    bilinear = _bilinear(heights, xs, ys, x_m, y_m)
    if not np.any(under):
        return bilinear
    lift = r - np.sqrt(r**2 - d2[under])  # how far above the centre's bottom a vertex may sit
    return float(max(bilinear, np.max(heights[under] - lift)))


def _bilinear(heights: np.ndarray, xs: np.ndarray, ys: np.ndarray, x: float, y: float) -> float:
    ix = np.clip(np.searchsorted(xs, x) - 1, 0, len(xs) - 2)
    iy = np.clip(np.searchsorted(ys, y) - 1, 0, len(ys) - 2)
    tx = (x - xs[ix]) / (xs[ix + 1] - xs[ix])
    ty = (y - ys[iy]) / (ys[iy + 1] - ys[iy])
    h = heights
    return float((1 - ty) * ((1 - tx) * h[iy, ix] + tx * h[iy, ix + 1])
                 + ty * ((1 - tx) * h[iy + 1, ix] + tx * h[iy + 1, ix + 1]))
