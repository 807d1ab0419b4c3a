"""Several passes over one part: a raster of its taught path shifted sideways by a stepover,
the removal grid carried from pass to pass (C MuJoCo, numpy).

The stepover runs at +90 degrees (counter-clockwise, seen from above) from the direction
between the path's first and last waypoints: for the built-in parts, along world +y. Pass i's
path is the taught one moved by i x stepover. Each pass is a part of one cell with a shared
removal grid (`Cell.assemble`), so the start postures are solved for every pass and the grid
of one pass is where the next one starts (`Twin.reset(removal_depth_m=...)`).
"""

from __future__ import annotations

import dataclasses
from typing import Callable, Dict

import numpy as np

from grind_mjx.control.state import EpisodeParams
from grind_mjx.twin.cell import Cell
from grind_mjx.twin.twin import Twin

MAX_PASSES = 50


def stepover_direction(waypoints_xy_m: np.ndarray) -> np.ndarray:
    """Unit vector (2,) in world (x, y): +90 degrees from the first-to-last waypoint."""
    along = np.asarray(waypoints_xy_m[-1], float) - np.asarray(waypoints_xy_m[0], float)
    return np.array([-along[1], along[0]]) / np.linalg.norm(along)


def raster_cell(cell: Cell, part: str, passes: int, stepover_m: float) -> Cell:
    """The cell of `passes` copies of `part` ("<part>@<i>"), pass i's taught path shifted by
    i x `stepover_m` (m) sideways, with one removal grid over them all.

    Raises ValueError naming --passes or --stepover for a raster that is not an integer count
    in [1, MAX_PASSES], a stepover that is not > 0, a path that leaves the part, or one the arm
    cannot reach; and when the cell does not simulate removal."""
    if isinstance(passes, bool) or not isinstance(passes, (int, np.integer)) or not (
            1 <= passes <= MAX_PASSES):
        raise ValueError(f"--passes must be an integer in [1, {MAX_PASSES}], got {passes!r}")
    if not np.isfinite(stepover_m) or stepover_m <= 0:
        raise ValueError(f"--stepover must be finite and > 0 mm, got {stepover_m * 1e3!r}")
    if not cell.cfg.removal.enabled:
        raise ValueError("--passes needs removal on (--removal on): a raster is judged by the "
                         "depth it leaves")
    base = cell.parts[cell.part_index(part)]
    shift = stepover_direction(base.waypoints_xy_m) * stepover_m
    low = np.asarray(base.origin_xy_m) + cell.consts.head_radius_m
    high = (np.asarray(base.origin_xy_m) + np.asarray(base.step_xy_m)
            * (np.array(base.grid_m.shape[::-1]) - 1) - cell.consts.head_radius_m)
    built = []
    for i in range(passes):
        xy = base.waypoints_xy_m + i * shift
        if np.any(xy < low - 1e-9) or np.any(xy > high + 1e-9):
            raise ValueError(f"--stepover / --passes: pass {i + 1} of {passes} "
                             f"({i * stepover_m * 1e3:.1f} mm aside) leaves the part "
                             f"{part!r} (its waypoints must stay a head radius inside it)")
        built.append(dataclasses.replace(base, name=f"{part}@{i}", waypoints_xy_m=xy))
    return Cell.assemble(cell.cfg, built, shared_removal_grid=True)


def stepover_m(raster: Cell) -> float:
    """The stepover of a raster cell (m): how far its second pass lies from its first."""
    if len(raster.parts) < 2:
        return 0.0
    return float(np.linalg.norm(raster.parts[1].waypoints_xy_m[0]
                                - raster.parts[0].waypoints_xy_m[0]))


def run_raster(raster: Cell, params: EpisodeParams,
               controller: Callable[[EpisodeParams], Callable]) -> Dict[str, np.ndarray]:
    """Every pass of `raster` in the twin, one after the other, each starting on the grid the
    one before left. `params`: the episode every pass repeats (its part is set per pass);
    `controller(params) -> obs -> action`, made afresh for each pass.

    Returns the last pass's removal fields (`grind_mjx.twin.twin.removal_fields`) and
    "pass_volume_m3" (passes,), "normal_force_n" (passes, T) (NaN after a termination)."""
    twin = Twin(raster)
    depth, forces, volumes, previous = None, [], [], 0.0
    steps = raster.cfg.episode_steps
    for i in range(len(raster.parts)):
        p = params._replace(part=i)
        trace = twin.rollout(p, controller(p), removal_depth_m=depth)
        depth = trace["removal_depth_m"]
        force = np.full(steps, np.nan)
        force[:len(trace["normal_force_n"])] = trace["normal_force_n"]
        forces.append(force)
        volumes.append(float(trace["removed_volume_m3"]) - previous)
        previous = float(trace["removed_volume_m3"])
    out = {k: trace[k] for k in ("removal_depth_m", "removal_origin_xy_m", "removal_cell_m",
                                 "removed_volume_m3")}
    out.update(pass_volume_m3=np.array(volumes), normal_force_n=np.array(forces))
    return out


def band_points(raster: Cell, arcs_xy_m: np.ndarray, cell_m: float):
    """(lateral offsets (M,) m, the ground area's sample points (M, N, 2)): the first pass's
    centre-line points `arcs_xy_m` (N, 2), shifted sideways every `cell_m` from the first
    pass to the last."""
    shift = stepover_direction(raster.parts[0].waypoints_xy_m)
    offsets = np.arange(0.0, (len(raster.parts) - 1) * stepover_m(raster) + 1e-12, cell_m)
    return offsets, arcs_xy_m[None] + offsets[:, None, None] * shift
