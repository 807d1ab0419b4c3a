"""evaluate.py --passes N --stepover MM: every controller grinds a raster of N passes over
each part in the twin (`grind_mjx.twin.raster`), and the whole ground area is judged: its
mean depth against what the passes' overlap should leave, its uniformity, its deepest and
shallowest points (numpy; no JAX)."""

from __future__ import annotations

import json
import os
from typing import Dict

import numpy as np

from grind_mjx import policy_io
from grind_mjx.control import classical, removal, streams
from grind_mjx.control.classical import CONTROLLERS
from grind_mjx.evaluation import baselines, plots, removal_metrics
from grind_mjx.twin import raster as raster_mod
from grind_mjx.twin.cell import Cell


def expected_depth_m(cell: Cell, force_n: float, spacing_m) -> float:
    """The depth a raster at a constant `force_n` leaves where its grooves overlap (m): one
    groove's cross-section k_p v_c F / v_f (docs/removal.md) spread over the grooves'
    `spacing_m` (m; where the path runs at an angle to the stepover, the stepover times the
    sine of that angle), averaged over the spacings given."""
    cfg = cell.cfg
    v_c = removal.cutting_speed_m_per_s(cfg.feed_speed_m_per_s, cfg, cell.consts.head_radius_m,
                                        np)
    area = cfg.removal.preston_coefficient_per_pa * v_c * force_n / cfg.feed_speed_m_per_s
    return float(np.mean(area / np.asarray(spacing_m)))


def area_metrics(raster: Cell, params, out: Dict[str, np.ndarray]):
    """The ground area's figures, and its cross-section at the middle of the steady pass
    (lateral offset (M,) m, depth (M,) m). The area spans the first pass's centre line to the
    last's, over the steady part of the pass (`removal_metrics.steady_window`). Its edges hold the
    first and last grooves' outer flanks, so the figures are of a raster of that width, not of
    an endless one."""
    passes, stepover_m = len(raster.parts), raster_mod.stepover_m(raster)
    cell_m = float(out["removal_cell_m"])
    arcs, points = removal_metrics.centre_points(raster, params._replace(part=0), cell_m)
    steady = removal_metrics.steady_window(raster, params, arcs)
    offsets, band = raster_mod.band_points(raster, points[steady], cell_m)
    depth = removal_metrics.sample_grid(out["removal_depth_m"], out["removal_origin_xy_m"],
                                        cell_m, band.reshape(-1, 2)).reshape(band.shape[:2])
    tangent = np.gradient(points[steady], axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    side = raster_mod.stepover_direction(raster.parts[0].waypoints_xy_m)
    spacing = stepover_m * np.abs(tangent[:, 0] * side[1] - tangent[:, 1] * side[0])
    expected = expected_depth_m(raster, float(params.target_force_n), spacing)
    mean = float(np.mean(depth))
    middle = depth.shape[1] // 2
    return ({"passes": passes, "stepover_mm": stepover_m * 1e3, "depth_mean_um": mean * 1e6,
             "expected_depth_um": expected * 1e6, "depth_cv": float(np.std(depth) / mean),
             "max_over_mean": float(np.max(depth) / mean),
             "min_over_mean": float(np.min(depth) / mean),
             "volume_mm3": float(out["removed_volume_m3"]) * 1e9,
             "pass_volume_mm3": [v * 1e9 for v in out["pass_volume_m3"]],
             "terminated_passes": int(np.sum(np.isnan(out["normal_force_n"][:, -1])))},
            (offsets, depth[:, middle]))


def default_stepover_m(cell: Cell) -> float:
    """The Hertz patch's radius at the target force on flat stock (m): neighbouring grooves
    then overlap by half their width."""
    cfg = cell.cfg
    return float(removal.patch_radius_m(cfg.target_force_n, 0.0, cell.consts.head_radius_m,
                                        cfg.removal.contact_modulus_pa, np))


def raster_cells(cells: Dict[str, Cell], passes: int, stepover_m=None) -> Dict[str, Cell]:
    """Each part's raster cell (`grind_mjx.twin.raster.raster_cell`), `stepover_m` None: the
    default (`default_stepover_m`); built, and so checked, before any evaluation runs."""
    return {wp: raster_mod.raster_cell(cell, wp, passes, stepover_m or default_stepover_m(cell))
            for wp, cell in cells.items()}


def raster_report(rasters: Dict[str, Cell], policy, gains, seed: int, out_dir: str,
                  log=print) -> Dict:
    """Every controller's raster on each part, on the first episode of evaluate.py's set:
    writes raster.json and raster_<part>.png into `out_dir` and returns the report."""
    report = {}
    for wp, raster in rasters.items():
        params = streams.episode_set(raster, 1, "evaluation", seed, raster.part_names[0])[0]
        ctrls = classical.controller_table(raster.cfg, gains, policy, np)
        report[wp], profiles = {}, {}
        for name in CONTROLLERS:
            out = raster_mod.run_raster(raster, params,
                                        lambda p, c=ctrls[name]: baselines.stateful(c, p))
            report[wp][name], profiles[name] = area_metrics(raster, params, out)
            if name == "ppo":
                grid = (name, out["removal_depth_m"], out["removal_origin_xy_m"],
                        float(out["removal_cell_m"]))
        plots.removal_plot(profiles, grid, report[wp]["ppo"]["expected_depth_um"],
                           os.path.join(out_dir, f"raster_{wp}.png"),
                           f"{wp}: {len(raster.parts)} passes, "
                           f"{raster_mod.stepover_m(raster) * 1e3:g} mm apart",
                           xlabel="sideways from the first pass [mm]",
                           ylabel="depth mid-pass [um]")
        log(f"{wp}: raster depth CV " + ", ".join(
            f"{c} {report[wp][c]['depth_cv']:.3f}" for c in CONTROLLERS))
    data = json.dumps(report, indent=2).encode()
    policy_io.atomic_write(os.path.join(out_dir, "raster.json"), lambda f: f.write(data))
    return report
