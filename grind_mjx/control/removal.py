"""Material removal: Preston's law over the head's Hertz patch, onto a depth grid per episode
(numpy or jax.numpy, `xp`; docs/removal.md).

Each control period removes the volume k_p F_n v_c dt, F_n the period's mean normal force and
v_c the cutting speed. It spreads over the cells of the episode's grid as the Hertz pressure
p(r) = p0 sqrt(1 - r^2 / a^2), integrated exactly along the straight line the contact point
moved in the period, so the grid holds the depth a continuous pass leaves. The weights are
normalised over the grid, so the grid's volume is k_p sum(F_n v_c dt) to rounding. The
contact then sees the part lowered by the pressure-weighted depth under the head
(`depth_under_head`).

The grid is world-aligned, over the (x, y) the episode's path can reach plus the largest patch;
depths are along the local normal, which on the parts allowed (radius of curvature >= 2
head radii, slopes of a few degrees) differs from the vertical by well under 1 %.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from grind_mjx.control import removal_grid as grid
from grind_mjx.task import arrays
from grind_mjx.task.config import CellConfig

MIN_SEGMENT_M = 1e-7
"""Below this the contact point is taken as standing still in a period (m)."""


TRACE_KEYS = ("cutting_speed_m_per_s", "trailing_depth_m", "peak_depth_m")
"""The per-step metrics removal adds to a step's (`control.finish_step`), from `RemovalState`."""


class RemovalState(NamedTuple):
    """An episode's removal so far (scalars unless noted)."""

    depth_m: object
    """(Gy, Gx) depth removed at each cell's centre (m); row i at y = origin_y + (i + 0.5) h."""
    volume_m3: object
    """Volume removed (m^3)."""
    patch_radius_m: object
    """Hertz radius of the last period's patch (m); 0 before the first contact."""
    cutting_speed_m_per_s: object
    """The last period's cutting speed (m/s)."""
    trailing_depth_m: object
    """The depth (m) on the groove's centre line just behind the last period's patch (its
    radius and a cell back from the contact, against the motion): the depth this pass leaves
    there, which the head no longer changes."""
    peak_depth_m: object
    """The deepest cell the last period ground, after its removal (m); 0 where it ground
    nothing. Depth only grows, so a cell past the target depth here is a gouge or a dwell
    mark as it forms, not a period later."""
    force_target_n: object
    """(T + 2,) the force that leaves the target depth in each control period (N), entry j the
    period ending j periods into the episode (`grind_mjx.control.depth_schedule`), with
    `removal.schedule_force`; (0,) without."""


def max_patch_radius_m(cfg: CellConfig, head_radius_m: float) -> float:
    """The patch's radius at the safety force on a flat part (m): the grid's margin."""
    return float(patch_radius_m(cfg.safety_force_n, 0.0, head_radius_m,
                                cfg.removal.contact_modulus_pa, np))


def patch_radius_m(force_n, curvature_per_m, head_radius_m, modulus_pa, xp):
    """Hertz contact radius a = (3 F R* / (4 E*))^(1/3) (m), 1/R* = 1/R_head + curvature.

    `curvature_per_m`: the part's curvature along the path (1/m, + convex); the patch is
    taken circular (the across-path curvature is left out). A concave part's curvature is
    capped at a tenth of the head's, where the head would touch along a ring.
    """
    inv_r = xp.maximum(1.0 / head_radius_m + curvature_per_m, 0.1 / head_radius_m)
    return (3.0 * xp.maximum(force_n, 0.0) / (4.0 * modulus_pa * inv_r)) ** (1.0 / 3.0)


def cutting_speed_m_per_s(feed_speed_m_per_s, cfg: CellConfig, head_radius_m, xp):
    """Speed of the head's surface over the part at the contact (m/s).

    A ball head on a spindle inclined `lead_angle_deg` from the normal touches the part at
    that angle from its pole, so its surface moves at omega R sin(lead) there, across the
    path (the lead is along it); the feed adds at right angles.
    """
    spin = cfg.spindle_speed_rad_per_s * head_radius_m * math.sin(
        math.radians(cfg.removal.lead_angle_deg))
    return xp.sqrt(spin * spin + feed_speed_m_per_s * feed_speed_m_per_s)


def flat_stock_depth_m(force_n, cfg: CellConfig, head_radius_m, xp=np):
    """Centre-line depth of one pass on flat stock at constant force and feed (m): the Hertz
    closed form h0 = 3 k_p v_c F / (4 a v_f), the depth a force target stands for."""
    a = patch_radius_m(force_n, 0.0, head_radius_m, cfg.removal.contact_modulus_pa, xp)
    v_f = cfg.feed_speed_m_per_s
    v_c = cutting_speed_m_per_s(v_f, cfg, head_radius_m, xp)
    return 3.0 * cfg.removal.preston_coefficient_per_pa * v_c * force_n / (4.0 * a * v_f)


def grid_geometry(arcs_xy_m, cfg: CellConfig, head_radius_m: float):
    """(origins (P, 2) m, shape (Gy, Gx)): each part's grid covers the (x, y) points its path
    can reach, `arcs_xy_m` (P, N, 2), plus the largest patch and a cell; every part's grid
    has the same shape (the largest), so one compiled program serves them all."""
    cell = cfg.removal.cell_size_m
    margin = max_patch_radius_m(cfg, head_radius_m) + cell
    low = np.min(arcs_xy_m, axis=1) - margin
    high = np.max(arcs_xy_m, axis=1) + margin
    counts = np.ceil((high - low) / cell).astype(int)
    return low, (int(counts[:, 1].max()), int(counts[:, 0].max()))


def initial_removal_state(batch, grid_shape, xp, force_target_n=None) -> RemovalState:
    """Nothing removed yet, for batch shape `batch` and grid shape (Gy, Gx); `force_target_n`
    batch + (T + 2,) (`depth_schedule.force_schedule_n`), or none (batch + (0,))."""
    zero = xp.zeros(batch)
    schedule = xp.zeros(tuple(batch) + (0,)) if force_target_n is None else force_target_n
    return RemovalState(xp.zeros(tuple(batch) + tuple(grid_shape)), zero, zero, zero, zero,
                        zero, schedule)


def carried_over(state: RemovalState, depth_m, cfg: CellConfig, xp) -> RemovalState:
    """`state` (an episode's start) on a part already ground to `depth_m` (Gy, Gx) (m): the
    grid is that, and the volume counts on from what it holds (cells of cell_size_m^2), so a
    raster of passes adds up."""
    depth = xp.array(depth_m, dtype=state.depth_m.dtype)  # a copy: numpy's removal adds in place
    return state._replace(depth_m=depth,
                          volume_m3=xp.sum(depth, axis=(-2, -1)) * cfg.removal.cell_size_m ** 2)


def window_half_cells(cfg: CellConfig, head_radius_m: float) -> int:
    """Half the side of the square of cells a period's removal can touch, less one: the
    largest patch's radius and twice the feed of a period (the contact point outruns the
    head's centre on a concave part), in cells, and one more."""
    reach = (max_patch_radius_m(cfg, head_radius_m)
             + 2.0 * cfg.feed_speed_m_per_s * cfg.control_period_s)
    return int(math.ceil(reach / cfg.removal.cell_size_m)) + 1


def window_shape(grid_shape, cfg: CellConfig, head_radius_m: float):
    """(w_y, w_x): the square of `window_half_cells` around a cell, within the grid's shape."""
    side = 2 * window_half_cells(cfg, head_radius_m) + 1
    return min(side, grid_shape[0]), min(side, grid_shape[1])


def _chord_integral_between(lo, hi, b, b2, xp):
    """Twice the integral of sqrt(b^2 - t^2) over t from `lo` to `hi`, for |lo|, |hi| <= b
    (b > 0, b2 = b^2): the antiderivative t sqrt(b^2 - t^2) + b^2 arcsin(t / b), in as few
    array operations as it takes (each costs numpy about a microsecond on a window)."""
    return (hi * xp.sqrt(xp.maximum(b2 - hi * hi, 0.0))
            - lo * xp.sqrt(xp.maximum(b2 - lo * lo, 0.0))
            + b2 * (xp.arcsin(hi / b) - xp.arcsin(lo / b)))


def _clip(value, low, high, xp):
    # minimum of maximum, in numpy and jax alike (the compiled program is written with it)
    return xp.minimum(xp.maximum(value, low), high)


def point_weights(x, y, centre_xy_m, radius_m, xp):
    """B + (w_y, w_x): the Hertz pressure's shape sqrt(1 - r^2 / a^2) about `centre_xy_m`
    (B + (2,), m) at the cells' centres x B + (1, w_x), y B + (w_y, 1) (m)."""
    a2 = xp.maximum(radius_m, 1e-9)[..., None, None] ** 2
    dx, dy = x - centre_xy_m[..., 0, None, None], y - centre_xy_m[..., 1, None, None]
    return xp.sqrt(xp.maximum(1.0 - (dx * dx + dy * dy) / a2, 0.0))


def patch_weights(x, y, start_xy_m, end_xy_m, radius_m, xp):
    """B + (w_y, w_x): `point_weights` integrated along the segment from `start_xy_m` to
    `end_xy_m` (B + (2,), m), over the segment's length. For a segment shorter than
    `MIN_SEGMENT_M`: the pressure at `end_xy_m`."""
    seg = end_xy_m - start_xy_m
    length = xp.sqrt((seg * seg).sum(axis=-1))
    moving = length > MIN_SEGMENT_M
    safe = xp.where(moving, length, 1.0)
    ux = xp.where(moving, seg[..., 0] / safe, 1.0)[..., None, None]
    uy = xp.where(moving, seg[..., 1] / safe, 0.0)[..., None, None]
    a = xp.maximum(radius_m, 1e-9)[..., None, None]
    dx, dy = x - end_xy_m[..., 0, None, None], y - end_xy_m[..., 1, None, None]
    return _segment_weights(dx, dy, ux, uy, safe[..., None, None], a,
                            moving[..., None, None], xp)


def _segment_weights(dx, dy, ux, uy, length, a, moving, xp):
    """`patch_weights` from each cell's offset (dx, dy) from the segment's end (m), the
    segment's direction (ux, uy), `length` (m; 1 where not `moving`) and the patch radius `a`
    (m). `moving`: a bool array, or for one numpy episode a Python bool, which computes only
    the branch taken."""
    # along-segment and lateral coordinates of each cell from the segment's end
    along = dx * ux + dy * uy
    half_chord2 = a * a - (dx * dx + dy * dy - along * along)
    inside = half_chord2 > 0.0
    if moving is False:
        point = xp.sqrt(xp.maximum(half_chord2 - along * along, 0.0)) / a
        return xp.where(inside, point, 0.0)
    b2 = xp.where(inside, half_chord2, 1.0)
    b = xp.sqrt(b2)
    # the patch's centre ran from along = +length (start) to 0 (end): integrate the chord
    # of half-length b over the cell's relative positions along - tau, tau in [-length, 0]
    hi = _clip(along + length, -b, b, xp)
    lo = _clip(along, -b, b, xp)
    swept = _chord_integral_between(lo, hi, b, b2, xp) / (2.0 * a * length)
    if moving is True:
        return xp.where(inside, swept, 0.0)
    point = xp.sqrt(xp.maximum(half_chord2 - along * along, 0.0)) / a
    return xp.where(inside, xp.where(moving, swept, point), 0.0)


def _trailing_depth(x, y, trail_x, trail_y, depth_m, cfg: CellConfig, xp):
    """B: `depth_m` B + (w_y, w_x), at the cells' centres x B + (1, w_x), y B + (w_y, 1),
    bilinear at (trail_x, trail_y) (B + (1, 1), m)."""
    cell = cfg.removal.cell_size_m
    hat = (xp.maximum(1.0 - xp.abs(x - trail_x) / cell, 0.0)
           * xp.maximum(1.0 - xp.abs(y - trail_y) / cell, 0.0))
    return (hat * depth_m).sum(axis=(-2, -1))


def remove(removal: RemovalState, origin_xy_m, window, start_point_m, end_point_m,
           start_normal, end_normal, normal_force_n, feed_speed, cfg: CellConfig,
           head_radius_m, xp) -> RemovalState:
    """One control period's removal: k_p F_n v_c dt over the patch the contact swept.

    Args:
      origin_xy_m: B + (2,) the grid's origin (m); window: `window_shape`.
      start_point_m, end_point_m: B + (3,) the contact point at the period's start and end (m);
      start_normal, end_normal: B + (3,) the part's normal there.
      normal_force_n: B, the period's mean normal force (N); feed_speed: B (m/s).
    """
    if xp is np and removal.depth_m.ndim == 2:
        return _remove_one(removal, origin_xy_m, window, start_point_m, end_point_m,
                           start_normal, end_normal, normal_force_n, feed_speed, cfg,
                           head_radius_m)
    rc = cfg.removal
    move = end_point_m - start_point_m
    move2 = (move * move).sum(axis=-1)
    # the curvature along the path from the turn of the normal over the distance moved
    curvature = xp.where(move2 > MIN_SEGMENT_M ** 2,
                         ((end_normal - start_normal) * move).sum(axis=-1)
                         / xp.maximum(move2, MIN_SEGMENT_M ** 2), 0.0)
    force = xp.maximum(normal_force_n, 0.0)
    radius = patch_radius_m(force, curvature, head_radius_m, rc.contact_modulus_pa, xp)
    speed = cutting_speed_m_per_s(feed_speed, cfg, head_radius_m, xp)
    volume = rc.preston_coefficient_per_pa * force * speed * cfg.control_period_s
    move_xy = move[..., :2]
    move_len = xp.sqrt((move_xy * move_xy).sum(axis=-1))
    if arrays.is_numpy(xp):
        window = grid.numpy_window(window, _reach_m(radius, move_len, cfg), rc.cell_size_m)
    index, x, y = grid.cells_around(removal.depth_m, origin_xy_m, end_point_m[..., :2], window,
                                    rc.cell_size_m, xp)
    weights = patch_weights(x, y, start_point_m[..., :2], end_point_m[..., :2], radius, xp)
    total = weights.sum(axis=(-2, -1))
    scale = xp.where(total > 0.0, volume / (xp.where(total > 0.0, total, 1.0)
                                            * rc.cell_size_m ** 2), 0.0)
    added = scale[..., None, None] * weights
    # the depth just behind the patch, bilinear between the window's cell centres
    back = (radius + rc.cell_size_m) / xp.maximum(move_len, MIN_SEGMENT_M)
    back = xp.where(move_len > MIN_SEGMENT_M, back, 0.0)
    trail = end_point_m[..., :2] - back[..., None] * move_xy
    ground = grid.gather(removal.depth_m, index) + added
    trailing = _trailing_depth(x, y, trail[..., 0, None, None], trail[..., 1, None, None],
                               ground, cfg, xp)
    return RemovalState(depth_m=grid.add_at(removal.depth_m, index, added),
                        volume_m3=removal.volume_m3 + xp.where(total > 0.0, volume, 0.0),
                        patch_radius_m=radius, cutting_speed_m_per_s=speed,
                        trailing_depth_m=trailing,
                        peak_depth_m=xp.where(added > 0.0, ground, 0.0).max(axis=(-2, -1)),
                        force_target_n=removal.force_target_n)


def _reach_m(radius_m, move_len_m, cfg: CellConfig):
    """How far from a period's end point its removal reaches (m, numpy): the patch swept back
    along the move, and the trailing depth's cells (a radius and two cells behind)."""
    return radius_m + np.maximum(move_len_m, 2.0 * cfg.removal.cell_size_m)


def _remove_one(removal, origin_xy_m, window, start_point_m, end_point_m, start_normal,
                end_normal, normal_force_n, feed_speed, cfg: CellConfig, head_radius_m):
    """`remove` for one numpy episode, with the same numbers: its scalars in Python floats
    (numpy's 0-d arithmetic costs about a microsecond an operation, which a period's few
    dozen of them made most of removal's cost), its cells with the same kernels."""
    rc = cfg.removal
    sx, sy, sz = start_point_m.tolist()
    ex, ey, ez = end_point_m.tolist()
    mx, my, mz = ex - sx, ey - sy, ez - sz
    move2 = mx * mx + my * my + mz * mz
    curvature = 0.0
    if move2 > MIN_SEGMENT_M ** 2:
        nx, ny, nz = (end_normal - start_normal).tolist()
        curvature = (nx * mx + ny * my + nz * mz) / max(move2, MIN_SEGMENT_M ** 2)
    force = max(float(normal_force_n), 0.0)
    radius = float(patch_radius_m(force, curvature, head_radius_m, rc.contact_modulus_pa, np))
    speed = float(cutting_speed_m_per_s(feed_speed, cfg, head_radius_m, np))
    volume = rc.preston_coefficient_per_pa * force * speed * cfg.control_period_s
    move_len = math.sqrt(mx * mx + my * my)
    moving = move_len > MIN_SEGMENT_M
    window = grid.numpy_window(window, _reach_m(radius, move_len, cfg), rc.cell_size_m)
    index, x, y = grid.cells_around(removal.depth_m, origin_xy_m, end_point_m[:2], window,
                                    rc.cell_size_m, np)
    length = move_len if moving else 1.0
    weights = _segment_weights(x - ex, y - ey, mx / length if moving else 1.0,
                               my / length if moving else 0.0, length, max(radius, 1e-9),
                               moving, np)
    total = float(weights.sum())
    scale = volume / (total * rc.cell_size_m ** 2) if total > 0.0 else 0.0
    added = scale * weights
    back = (radius + rc.cell_size_m) / max(move_len, MIN_SEGMENT_M) if moving else 0.0
    ground = grid.gather(removal.depth_m, index) + added
    trailing = _trailing_depth(x, y, ex - back * mx, ey - back * my, ground, cfg, np)
    peak = float(np.max(ground, where=added > 0.0, initial=0.0))
    return RemovalState(depth_m=grid.add_at(removal.depth_m, index, added),
                        volume_m3=removal.volume_m3 + (volume if total > 0.0 else 0.0),
                        patch_radius_m=np.float64(radius),
                        cutting_speed_m_per_s=np.float64(speed), trailing_depth_m=trailing,
                        peak_depth_m=np.float64(peak), force_target_n=removal.force_target_n)


def depth_under_head(removal: RemovalState, origin_xy_m, window, point_m, cfg: CellConfig,
                     xp):
    """B: the removed depth the contact at `point_m` (B + (3,), m) meets (m), the grid's depth
    weighted by the last period's Hertz pressure centred there (0 before any contact);
    `window`: `window_shape`."""
    here = point_m[..., :2]
    if arrays.is_numpy(xp):
        window = grid.numpy_window(window, removal.patch_radius_m, cfg.removal.cell_size_m)
    index, x, y = grid.cells_around(removal.depth_m, origin_xy_m, here, window,
                                    cfg.removal.cell_size_m, xp)
    weights = point_weights(x, y, here, removal.patch_radius_m, xp)
    total = weights.sum(axis=(-2, -1))
    if xp is np and not np.ndim(total):  # one episode: the same, without 0-d arrays
        total = float(total)
        return np.float64(float((weights * grid.gather(removal.depth_m, index)).sum()) / total
                          if total > 0.0 else 0.0)
    return xp.where(total > 0.0,
                    (weights * grid.gather(removal.depth_m, index)).sum(axis=(-2, -1))
                    / xp.where(total > 0.0, total, 1.0), 0.0)


def end_fields(removal: RemovalState, origin_xy_m, cfg: CellConfig, xp):
    """An episode's removal as the rollouts return it: "removal_depth_m" (Gy, Gx) (m, row i
    at y = origin_y + (i + 0.5) cell), "removal_origin_xy_m" (2,) (the grid's corner, m),
    "removal_cell_m" () and "removed_volume_m3" (). Leading batch axes carry over."""
    return {"removal_depth_m": removal.depth_m, "removal_origin_xy_m": origin_xy_m,
            "removal_cell_m": xp.full(xp.shape(removal.volume_m3), cfg.removal.cell_size_m),
            "removed_volume_m3": removal.volume_m3}


def target_depth_m(target_force_n, cfg: CellConfig, head_radius_m, xp):
    """h* (m): `removal.target_depth_um`, or with 0 there the depth `target_force_n` leaves on
    flat stock (`flat_stock_depth_m`)."""
    if cfg.removal.target_depth_um:
        return cfg.removal.target_depth_um * 1e-6 + 0.0 * target_force_n
    return flat_stock_depth_m(target_force_n, cfg, head_radius_m, xp)


def depth_error(removal: RemovalState, travelled_m, target_force_n, cfg: CellConfig,
                head_radius_m, xp):
    """The "depth_error" reward term: -|h - h*| / h*, floored at -max_step_penalty, h the
    trailing depth (`RemovalState.trailing_depth_m`); 0 until the head has travelled
    `travelled_m` past one patch diameter and two cells, where h is the groove's run-in."""
    target = target_depth_m(target_force_n, cfg, head_radius_m, xp)
    if xp is np and not np.ndim(travelled_m):  # one episode: the same, in floats
        target, trailing = float(target), float(removal.trailing_depth_m)
        error = -min(abs(trailing - target) / target, cfg.max_step_penalty)
        started = float(travelled_m) > 2.0 * (float(removal.patch_radius_m)
                                              + cfg.removal.cell_size_m)
        return np.float64(error if started and math.isfinite(error) else 0.0)
    error = -xp.minimum(xp.abs(removal.trailing_depth_m - target) / target,
                        cfg.max_step_penalty)
    started = travelled_m > 2.0 * (removal.patch_radius_m + cfg.removal.cell_size_m)
    return xp.where(started & xp.isfinite(error), error, 0.0)


def overcut(removal: RemovalState, target_force_n, cfg: CellConfig, head_radius_m, xp):
    """The "overcut" reward term: -(h_peak - h*) / h* where the period ground a cell past the
    target depth h* (h_peak `RemovalState.peak_depth_m`), else 0; floored at -max_step_penalty.

    Unlike "depth_error", it counts from the first period: the start's dwell mark forms under
    a head that has not yet moved a patch's diameter, and the end's under one that stops."""
    target = target_depth_m(target_force_n, cfg, head_radius_m, xp)
    if xp is np and not np.ndim(removal.peak_depth_m):  # one episode: the same, in floats
        target = float(target)
        excess = max(float(removal.peak_depth_m) - target, 0.0) / target
        return np.float64(-min(excess, cfg.max_step_penalty) if math.isfinite(excess) else 0.0)
    excess = xp.maximum(removal.peak_depth_m - target, 0.0) / target
    penalty = -xp.minimum(excess, cfg.max_step_penalty)
    return xp.where(xp.isfinite(penalty), penalty, 0.0)
