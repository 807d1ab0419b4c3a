"""What a controller's force leaves on the part: the depth along the path's centre line, its
uniformity, gouges, under-cuts and dwell marks, from the removal grids of an episode set
(numpy; the grids of `grind_mjx.twin.batch_twin.BatchTwin.run` or MJX's rollouts)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Dict, Mapping, Sequence

import numpy as np

from grind_mjx import control
from grind_mjx.control import depth_schedule, removal
from grind_mjx.control.classical import COMPARED
from grind_mjx.control.state import EpisodeParams
from grind_mjx.task import surfaces

if TYPE_CHECKING:  # the twin's cell, as the functions take it; the goals need no MuJoCo
    from grind_mjx.twin.cell import Cell

GRID_KEYS = ("removal_depth_m", "removal_origin_xy_m", "removal_cell_m", "removed_volume_m3")
"""The trace fields `removal_metrics` reads: an episode's end grid, its corner, its cell size
and the volume removed (`grind_mjx.control.removal.end_fields`)."""
UNDERCUT_FRACTION = 0.8
"""A centre-line point is under-cut below this fraction of the target depth."""
DWELL_FLOOR = 0.1
"""The dwell marks are taken over at least this fraction of the target depth (a pass that
barely cut has no steady depth to be a ratio of)."""
DEPTH_CV_LIMIT = 0.03
"""Grinding to depth's uniformity goal: the centre-line depth CV at most this, and at most
`CV_FRACTION_OF_CONSTANT_FORCE` of the best constant-force controller's (docs/removal.md)."""
CV_FRACTION_OF_CONSTANT_FORCE = 0.5
"""The most of the best constant-force controller's depth CV a depth controller may leave."""
PEAK_LIMIT = 1.2
"""No point of the groove deeper than this times the target depth (no gouge)."""
DWELL_TOLERANCE = 0.1
"""The dwell marks at both ends within this fraction of the steady depth."""
CONSTANT_FORCE_CONTROLLERS = ("pi", "scheduled_pi", COMPARED)
"""The controllers that hold the target force, whose best depth CV sets the uniformity goal
(the fixed and the stiffness-scheduled PI, and a compared force policy where there is one)."""


def target_depth_m(cell: Cell, params: EpisodeParams) -> float:
    """The episode's target depth h* (m): `removal.target_depth_um`, or the depth its target
    force leaves on flat stock (`grind_mjx.control.removal.target_depth_m`)."""
    return float(removal.target_depth_m(float(params.target_force_n), cell.cfg,
                                        cell.consts.head_radius_m, np))


def sample_grid(depth_m: np.ndarray, origin_xy_m, cell_m: float, xy_m: np.ndarray) -> np.ndarray:
    """Depths (N,) of the grid (Gy, Gx) at points (N, 2) (m), bilinear between cell centres."""
    u = (xy_m - np.asarray(origin_xy_m)) / cell_m - 0.5  # in cells, from the first centre
    gy, gx = depth_m.shape
    i0 = np.clip(np.floor(u).astype(int), 0, [gx - 2, gy - 2])
    f = np.clip(u - i0, 0.0, 1.0)
    d = depth_m
    top = d[i0[:, 1], i0[:, 0]] * (1 - f[:, 0]) + d[i0[:, 1], i0[:, 0] + 1] * f[:, 0]
    bottom = d[i0[:, 1] + 1, i0[:, 0]] * (1 - f[:, 0]) + d[i0[:, 1] + 1, i0[:, 0] + 1] * f[:, 0]
    return top * (1 - f[:, 1]) + bottom * f[:, 1]


def centre_points(cell: Cell, params: EpisodeParams, cell_m: float):
    """(arc from the episode's start (N,) m, the groove's centre line there (N, 2) world
    (x, y) m), every cell along the arc the head covered. The centre line is where the head
    touches the part: off the taught path's (x, y) where the part slopes (by R_head
    sin(slope))."""
    p = control.as_params(params, np, np.float64)
    path = control.episode_path(cell.consts, p, np)
    arcs = np.arange(0.0, cell.cfg.episode_travel_m + 1e-12, cell_m)
    centres = np.array([control.path_point(path.waypoints_m, path.cum_arc_m,
                                           path.start_arc_m + a, np)[:2] for a in arcs])
    contact, _ = surfaces.contact_point(cell.consts.bank, p.part, p.relief, centres,
                                        cell.consts.head_radius_m, np)
    return arcs, contact[:, :2]


def centre_line(cell: Cell, params: EpisodeParams, depth_m: np.ndarray, origin_xy_m,
                cell_m: float):
    """(arc (N,) m, depth on the groove's centre line there (N,) m) (`centre_points`)."""
    arcs, points = centre_points(cell, params, cell_m)
    return arcs, sample_grid(depth_m, origin_xy_m, cell_m, points)


def tracked_fraction(cell: Cell, params: EpisodeParams, force_n: np.ndarray,
                     arcs_m: np.ndarray) -> np.ndarray:
    """(F / F*)^(2/3) (N,) at the centre line's arcs `arcs_m` (N,) (m, `centre_line`) of one
    episode with `removal.schedule_force`, from its normal force trace `force_n` (T,) (N).

    At a point h ~ F^(2/3), so the depth over this is what the force for the depth F* would
    leave held exactly, and its own spread is the tracking's. Each period's ratio sits at the
    arc its head reached halfway through, averaged over the periods a patch at the target
    force takes to pass a point."""
    cfg = cell.cfg
    p = control.as_params(params, np, np.float64)
    schedule = depth_schedule.force_schedule_n(cell.consts, p,
                                               control.episode_path(cell.consts, p, np), cfg, np)
    steps = len(force_n)
    ratio = (np.maximum(force_n, 0.0) / schedule[1:steps + 1]) ** (2.0 / 3.0)
    periods = max(1, int(round(patch_diameter_m(cell, params)
                               / (cfg.feed_speed_m_per_s * cfg.control_period_s))))
    smoothed = np.convolve(ratio, np.ones(periods) / periods, mode="same")
    halfway = control.path_arc_m(0.0, np.arange(steps) + 0.5, cfg, np)
    return np.interp(arcs_m, halfway, smoothed)


def patch_diameter_m(cell: Cell, params: EpisodeParams) -> float:
    """The Hertz patch's diameter (m) at the episode's target force on flat stock."""
    return 2.0 * float(removal.patch_radius_m(float(params.target_force_n), 0.0,
                                              cell.consts.head_radius_m,
                                              cell.cfg.removal.contact_modulus_pa, np))


def zones_m(cell: Cell, params: EpisodeParams) -> float:
    """How far from each end of the pass the start and end zones reach (m): the feed ramp's
    distance and the patch's diameter at the target force, where the depth runs in and out."""
    ramp_m = 0.5 * cell.cfg.feed_speed_m_per_s * cell.cfg.feed_ramp_s
    return ramp_m + patch_diameter_m(cell, params)


def steady_window(cell: Cell, params: EpisodeParams, arcs_m: np.ndarray) -> np.ndarray:
    """Which of the centre line's arcs `arcs_m` (N,) (m) lie in the steady pass (N,) bool:
    after the start zone and before the end zone (`zones_m`)."""
    zone = zones_m(cell, params)
    return (arcs_m >= zone) & (arcs_m <= arcs_m[-1] - zone)


def episode_removal_metrics(cell: Cell, params: EpisodeParams, depth_m, origin_xy_m,
                            cell_m: float, volume_m3: float) -> Dict[str, float]:
    """One episode's figures (module docstring): over the steady part of the pass (after the
    start zone, before the end zone, `zones_m`) the centre-line depth's mean (um), its
    coefficient of variation, its maximum over the target depth (gouge) and the fraction under
    `UNDERCUT_FRACTION` of the target; the start and end zones' peak over that mean (dwell
    marks); the deepest point anywhere over the target (peak); the volume removed (mm^3)."""
    arcs, depth = centre_line(cell, params, np.asarray(depth_m), origin_xy_m, cell_m)
    zone = zones_m(cell, params)
    steady = steady_window(cell, params, arcs)
    target = target_depth_m(cell, params)
    mean = float(np.mean(depth[steady]))
    safe = max(mean, DWELL_FLOOR * target)
    return {"depth_mean_um": mean * 1e6,
            "depth_cv": float(np.std(depth[steady]) / max(mean, 1e-15)),
            "gouge_ratio": float(np.max(depth[steady]) / target),
            "peak_ratio": float(np.max(depth) / target),
            "undercut_fraction": float(np.mean(depth[steady] < UNDERCUT_FRACTION * target)),
            "dwell_start_ratio": float(np.max(depth[arcs < zone]) / safe),
            "dwell_end_ratio": float(np.max(depth[arcs > arcs[-1] - zone]) / safe),
            "volume_mm3": float(volume_m3) * 1e9,
            "target_depth_um": target * 1e6}


def removal_metrics(cell: Cell, params: Sequence[EpisodeParams],
                    traces: Dict[str, np.ndarray]) -> Dict[str, float]:
    """`episode_removal_metrics` over an episode set (traces with a leading (E,) axis, as
    `BatchTwin.run` returns them), averaged; "gouge_ratio" and "peak_ratio" are the worst
    episode's, and "depth_cv_max" the worst CV."""
    rows = [episode_removal_metrics(cell, p, traces["removal_depth_m"][i],
                                    traces["removal_origin_xy_m"][i],
                                    float(traces["removal_cell_m"][i]),
                                    traces["removed_volume_m3"][i])
            for i, p in enumerate(params)]
    out = {k: float(np.mean([r[k] for r in rows])) for k in rows[0]}
    for key in ("gouge_ratio", "peak_ratio"):
        out[key] = float(max(r[key] for r in rows))
    out["depth_cv_max"] = float(max(r["depth_cv"] for r in rows))
    return out


def depth_goals(removal_by_controller: Mapping[str, Mapping[str, float]],
                controller: str = "ppo") -> Dict[str, float]:
    """Whether `controller` ground to depth on one part, against the controllers that hold the
    target force on the same episodes: its depth CV at most `DEPTH_CV_LIMIT` and at most
    `CV_FRACTION_OF_CONSTANT_FORCE` of the best of `CONSTANT_FORCE_CONTROLLERS` present, its
    deepest point at most `PEAK_LIMIT` h*, both dwell marks within `DWELL_TOLERANCE`.

    `removal_by_controller`: controller name -> `removal_metrics`. Returns the figures, the
    CV limit they were held to, each goal's verdict ("cv_met", "peak_met", "dwell_met") and
    "met", all of them."""
    mine = removal_by_controller[controller]
    constant = [removal_by_controller[c]["depth_cv"] for c in CONSTANT_FORCE_CONTROLLERS
                if c in removal_by_controller and c != controller]
    cv_limit = min([DEPTH_CV_LIMIT] + [CV_FRACTION_OF_CONSTANT_FORCE * cv for cv in constant])
    dwell = max(abs(mine["dwell_start_ratio"] - 1.0), abs(mine["dwell_end_ratio"] - 1.0))
    out = {"depth_cv": mine["depth_cv"], "depth_cv_limit": cv_limit,
           "peak_ratio": mine["peak_ratio"], "dwell_start_ratio": mine["dwell_start_ratio"],
           "dwell_end_ratio": mine["dwell_end_ratio"],
           "cv_met": bool(mine["depth_cv"] <= cv_limit),
           "peak_met": bool(mine["peak_ratio"] <= PEAK_LIMIT),
           "dwell_met": bool(dwell <= DWELL_TOLERANCE)}
    out["met"] = out["cv_met"] and out["peak_met"] and out["dwell_met"]
    return out


def depth_goals_of(metrics_by_controller: Mapping[str, Mapping]) -> Dict[str, float]:
    """`depth_goals` of PPO from each controller's evaluation metrics (controller name -> a
    dict holding "removal", `removal_metrics`'s), leaving out the controllers without one."""
    return depth_goals({c: m["removal"] for c, m in metrics_by_controller.items()
                        if "removal" in m})


def goals_text(goals: Mapping[str, float]) -> str:
    """`depth_goals` in one line: the CV against its limit, the deepest point, the dwell marks
    and the verdict."""
    verdict = "met" if goals["met"] else "NOT met"
    return (f"depth CV {goals['depth_cv']:.4f} (goal <= {goals['depth_cv_limit']:.4f}), "
            f"deepest {goals['peak_ratio']:.2f} h*, dwell marks {goals['dwell_start_ratio']:.2f}"
            f" / {goals['dwell_end_ratio']:.2f}; depth goals {verdict}")


def first_episode(cell: Cell, params: EpisodeParams, traces: Dict[str, np.ndarray], name: str):
    """((arc (N,), centre-line depth (N,)), (name, grid, origin, cell size)) of the first
    episode of `traces`: what `grind_mjx.evaluation.plots.removal_plot` draws."""
    grid, origin = traces["removal_depth_m"][0], traces["removal_origin_xy_m"][0]
    size = float(traces["removal_cell_m"][0])
    return centre_line(cell, params, grid, origin, size), (name, grid, origin, size)
