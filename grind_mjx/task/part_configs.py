"""Configuration of the two parts that take their own settings: a user's height map
(`CellConfig.heightmap`) and the random parts (`CellConfig.procedural`)."""

from __future__ import annotations

import dataclasses
from typing import Tuple

from grind_mjx.task.validation import finite, positive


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
        if len(self.waypoints_xy_m) < 2:
            raise ValueError("heightmap.waypoints_xy_m needs at least two (x, y) waypoints, "
                             f"got {len(self.waypoints_xy_m)}")
        for i, wp in enumerate(self.waypoints_xy_m):
            if len(wp) != 2:
                raise ValueError(f"heightmap.waypoints_xy_m[{i}] must be (x, y), got {wp!r}")
            for v in wp:
                finite(f"heightmap.waypoints_xy_m[{i}]", v)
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
