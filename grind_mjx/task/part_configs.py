"""Configuration of the parts that take their own settings: a user's height map
(`CellConfig.heightmap`), a CAD mesh (`CellConfig.mesh`) and the random parts
(`CellConfig.procedural`)."""

from __future__ import annotations

import dataclasses
from typing import Tuple

from grind_mjx.task.validation import boolean, finite, positive


@dataclasses.dataclass(frozen=True)
class HeightmapConfig:
    """A user's part as a height map, the part called "heightmap".

    The map's row index runs along world y, its column index along world x; the part is centred
    at the workpiece mount (x = 0.5 m, y = 0 m) and its lowest height sits at the mount's top.
    """

    path: str = ""
    """A 2-D `.npy` array or a grayscale PNG; values are scaled linearly to `height_range_m`."""
    extent_x_m: float = 0.16
    """Length of the part along world x (m)."""
    extent_y_m: float = 0.12
    """Width of the part along world y (m)."""
    height_range_m: float = 0.01
    """Height of the highest map value above the lowest (m)."""
    waypoints_xy_m: Tuple[Tuple[float, float], ...] = ()
    """Taught waypoints, (x, y) in the part's frame (m, origin at the part's centre); z is taken
    from the surface. At least two."""

    def validate(self) -> "HeightmapConfig":
        """Raises ValueError naming the field (`heightmap.<name>`) and what it allows; checked
        only for a cell whose parts include "heightmap"."""
        if not self.path:
            raise ValueError("heightmap.path must name a .npy or .png file when the parts "
                             "include 'heightmap'")
        for name in ("extent_x_m", "extent_y_m", "height_range_m"):
            positive(f"heightmap.{name}", getattr(self, name))
        _waypoints("heightmap.waypoints_xy_m", self.waypoints_xy_m)
        return self


def _waypoints(name: str, waypoints, least: int = 2) -> None:
    """At least `least` finite (x, y) pairs; ValueError naming `name`."""
    if len(waypoints) < least:
        raise ValueError(f"{name} needs at least {least} (x, y) waypoints, got {len(waypoints)}")
    for i, wp in enumerate(waypoints):
        if len(wp) != 2:
            raise ValueError(f"{name}[{i}] must be (x, y), got {wp!r}")
        for v in wp:
            finite(f"{name}[{i}]", v)


@dataclasses.dataclass(frozen=True)
class MeshConfig:
    """A CAD part, the part called "mesh" (`grind_mjx.task.mesh_part`): an STL, OBJ or PLY
    file read with trimesh. Its upward-facing surface becomes the part's height grid; its
    xy bounding box's centre sits at the workpiece mount (x = 0.5 m, y = 0 m) and its lowest
    point on the mount's top, as a height map's does."""

    path: str = ""
    """The mesh file (.stl, .obj or .ply)."""
    unit_m: float = 1.0
    """Metres per unit of the file (0.001 for a file in millimetres)."""
    grid_step_m: float = 0.001
    """Largest spacing of the height grid the mesh is sampled on (m): its nodes span the
    bounding box, at most 1,024 a side."""
    facet_smoothing: bool = True
    """Smooth the height grid with a Gaussian of half the upward faces' median edge (in xy): a
    CAD part exported as facets has creases between them where the real surface has none, and
    a tool held along the normal would turn at every one. Off: the facets as they are."""
    waypoints_xy_m: Tuple[Tuple[float, float], ...] = ()
    """Taught waypoints, (x, y) in metres relative to the part's xy bounding-box centre; z is
    taken from the surface. At least two, or none with `path_file`."""
    path_file: str = ""
    """Instead of waypoints_xy_m: a CSV of the taught path as CAM software exports it, one
    point a row, x, y, z in the file's own frame and units (a header row is allowed); each
    point's z must lie on the part's surface within 1 mm. A tool axis per point is not read:
    the tool's axis is tool_axis's."""

    def validate(self) -> "MeshConfig":
        """Raises ValueError naming the field (`mesh.<name>`); checked only for a cell whose
        parts include "mesh". The file itself is checked when the part is built."""
        if not self.path:
            raise ValueError("mesh.path must name an .stl, .obj or .ply file when the parts "
                             "include 'mesh'")
        positive("mesh.unit_m", self.unit_m)
        positive("mesh.grid_step_m", self.grid_step_m)
        boolean("mesh.facet_smoothing", self.facet_smoothing)
        if bool(self.path_file) == bool(self.waypoints_xy_m):
            raise ValueError("mesh: give the taught path as mesh.waypoints_xy_m or as "
                             "mesh.path_file, one of the two")
        if self.waypoints_xy_m:
            _waypoints("mesh.waypoints_xy_m", self.waypoints_xy_m)
        return self


@dataclasses.dataclass(frozen=True)
class ProceduralConfig:
    """Random smooth parts drawn at every reset (`grind_mjx.task.surfaces.relief_from_uniforms`),
    the part called "procedural". Each is a sum of bumps and waves centred at the
    mount, with a taught path along x whose chords swing the open-loop force."""

    max_relief_m: float = 0.015
    """Largest height difference over a part (m); in (0, 0.03]."""
    min_radius_m: float = 0.05
    """Smallest radius of curvature anywhere on a part (m); at least 0.03 (twice the head's
    radius, so the head touches at one point)."""
    min_swing_fraction: float = 0.5
    """Without control, the taught path's chords swing the force by at least this fraction of
    target_force_n at stiffness_nominal_n_per_m; in (0, 1.5]."""
    extent_x_m: float = 0.16
    """Length of the part along world x over which bumps are placed (m)."""
    extent_y_m: float = 0.08
    """Width of the part along world y over which bumps are placed (m)."""

    def validate(self) -> "ProceduralConfig":
        """Raises ValueError naming the field (`procedural.<name>`) and what it allows."""
        for name in ("max_relief_m", "min_radius_m", "min_swing_fraction", "extent_x_m",
                     "extent_y_m"):
            positive(f"procedural.{name}", getattr(self, name))
        if self.max_relief_m > 0.03:
            raise ValueError(f"procedural.max_relief_m must be in (0, 0.03] m, got "
                             f"{self.max_relief_m!r}")
        if self.min_radius_m < 0.03:
            raise ValueError(f"procedural.min_radius_m must be >= 0.03 m (twice the head "
                             f"radius), got {self.min_radius_m!r}")
        if self.min_swing_fraction > 1.5:
            raise ValueError(f"procedural.min_swing_fraction must be in (0, 1.5], got "
                             f"{self.min_swing_fraction!r}")
        return self
