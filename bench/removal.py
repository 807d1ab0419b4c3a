"""Material removal's figures in one run: what it costs, how the engines agree, and the depth
the classical controllers leave.

    python bench/removal.py [--episodes 8] [--mjx-batch 64] [--out DIR]

- Cost: one twin, episodes one after another on one thread (the median episode), and a
  `BatchTwin` of 128 episodes (the better of two runs), each with removal off and on, the two
  alternating; MJX's `vmap(env.step)` as
  bench/throughput.py times it (`--mjx-batch` environments over 2 XLA CPU devices), off and on.
  Every ratio is a control period's time with removal over its time without.
- Agreement: the same zero-dz episode of each part family (and a height map) in MJX and in the
  twin: the RMS of the grids' difference over the mean depth, and the volumes.
- Depth: no control, the PI and the scheduled PI on evaluate.py's first episode set, removal
  on (`grind_mjx.evaluation.removal_metrics`).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from typing import List

import numpy as np


import common
from page import n3, table, each_result

ABOUT = common.About("Material removal", "removal's cost in both engines, MJX against the twin on "
                     "the depth, the classical controllers' depth",
                     command="python bench/removal.py", minutes=10)

PARTS = ("planar", "curved", "procedural", "heightmap")
ON = {"removal.enabled": True}


def heightmap_config(folder: str):
    """A height map no test uses: two crossing ridges over 0.16 x 0.12 m, 8 mm of relief."""
    from grind_mjx import HeightmapConfig

    x = np.linspace(-1, 1, 121)[None, :]
    y = np.linspace(-1, 1, 91)[:, None]
    heights = np.exp(-((x - 0.3 * y) / 0.5) ** 2) + 0.6 * np.exp(-((y + 0.2) / 0.6) ** 2)
    path = os.path.join(folder, "ridges.npy")
    np.save(path, heights)
    return HeightmapConfig(path=path, extent_x_m=0.16, extent_y_m=0.12, height_range_m=0.008,
                           waypoints_xy_m=((-0.05, -0.01), (0.0, 0.01), (0.05, 0.0)))


def twin_cost(cell_off, cell_on, episodes: int) -> dict:
    from grind_mjx.control import classical
    from grind_mjx.evaluation import baselines
    from grind_mjx.twin.batch_twin import BatchTwin
    from grind_mjx.twin.twin import Twin

    pi = lambda o, m: classical.pi_act(o, m, cell_off.cfg, classical.PIGains(), np)  # noqa: E731
    params = common.evaluation_episodes(cell_off, 128)
    cells = {"off": cell_off, "on": cell_on}
    twins = {label: Twin(cell) for label, cell in cells.items()}
    batches = {label: BatchTwin(cell, 128) for label, cell in cells.items()}
    rates = {label: [] for label in cells}
    batch_rates = {label: [] for label in cells}
    for label in cells:  # warm-up
        twins[label].rollout(params[0], baselines.stateful(pi, params[0]))
        batches[label].run(pi, params[:1])
    # off and on alternate, episode by episode, so a host that changes speed meets both alike
    for p in params[:episodes]:
        for label, twin in twins.items():
            t0 = time.perf_counter()
            taken = len(twin.rollout(p, baselines.stateful(pi, p))["reward"])
            rates[label].append(taken / (time.perf_counter() - t0))
    for _ in range(2):
        for label, batch in batches.items():
            t0 = time.perf_counter()
            batch.run(pi, params)
            batch_rates[label].append(128 * cell_off.cfg.episode_steps
                                      / (time.perf_counter() - t0))
    out = {label: {"twin_steps_per_s": float(np.median(rates[label])),
                   "batch_twin_128_steps_per_s": float(np.max(batch_rates[label]))}
           for label in cells}
    out["twin_cost_ratio"] = out["off"]["twin_steps_per_s"] / out["on"]["twin_steps_per_s"]
    out["batch_twin_cost_ratio"] = (out["off"]["batch_twin_128_steps_per_s"]
                                    / out["on"]["batch_twin_128_steps_per_s"])
    return out


def agreement(cell) -> list:
    import jax

    from grind_mjx import control
    from grind_mjx.mjx.env import GrindEnv
    from grind_mjx.mjx.rollout import make_rollout
    from grind_mjx.twin.twin import Twin

    drawn = common.evaluation_episodes(cell, 24)
    params = [next(p for p in drawn if int(p.part) == i) for i in range(len(cell.part_names))]
    steps = cell.cfg.episode_steps
    rollout = jax.jit(jax.vmap(make_rollout(GrindEnv(cell))))
    dz = np.zeros((len(params), steps), np.float32)
    mjx = rollout(control.stack_params(params, np.float32), dz,
                  jax.random.split(jax.random.PRNGKey(0), len(params)))
    rows = []
    for i, p in enumerate(params):
        twin = Twin(cell).rollout(p, dz[i].astype(np.float64))
        grid = twin["removal_depth_m"]
        ground = grid > 0.05 * grid.max()
        diff = np.asarray(mjx["removal_depth_m"][i]) - grid
        kp = cell.cfg.removal.preston_coefficient_per_pa
        preston = kp * cell.cfg.control_period_s * np.sum(
            np.maximum(twin["normal_force_n"], 0) * twin["cutting_speed_m_per_s"])
        rows.append({"part": cell.part_names[i],
                     "rms_over_mean_depth": float(np.sqrt(np.mean(diff[ground] ** 2))
                                                  / grid[ground].mean()),
                     "volume_twin_mm3": float(twin["removed_volume_m3"]) * 1e9,
                     "volume_mjx_mm3": float(mjx["removed_volume_m3"][i]) * 1e9,
                     "twin_volume_over_preston": float(twin["removed_volume_m3"] / preston)})
    return rows


def classical_depth(cells, episodes: int) -> dict:
    from grind_mjx.control import classical
    from grind_mjx.evaluation import baselines
    from grind_mjx.evaluation.removal_metrics import removal_metrics

    out = {}
    for wp, cell in cells.items():
        params = common.evaluation_episodes(cell, episodes)
        table = classical.controller_table(cell.cfg, classical.PIGains(), None, np)
        out[wp] = {name: removal_metrics(cell, params, baselines.run_episode_traces(
            cell, table[name], params, 0)) for name in ("none", "pi", "scheduled_pi")}
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=8)
    parser.add_argument("--mjx-batch", type=int, default=64)
    parser.add_argument("--out", default=common.default_dir("removal"))
    args = parser.parse_args(argv)
    from grind_mjx import runtime

    runtime.split_cpu_into_devices(2)
    from grind_mjx.mjx.env import GrindEnv
    from grind_mjx.twin.cell import Cell
    from throughput import bench_mjx

    folder = tempfile.mkdtemp()
    heightmap = heightmap_config(folder)
    result = {"twin": {}, "mjx": {}}
    for wp in ("planar", "curved"):
        result["twin"][wp] = twin_cost(Cell.build(wp), Cell.build(wp, **ON), args.episodes)
        print(wp, "twin", result["twin"][wp], flush=True)
    # the best of 8 repeats each, and off again after on: the host's speed drifts over minutes
    off = bench_mjx(GrindEnv(Cell.build("planar")), args.mjx_batch, 20, 8)
    on = bench_mjx(GrindEnv(Cell.build("planar", **ON)), args.mjx_batch, 20, 8)
    off_again = bench_mjx(GrindEnv(Cell.build("planar")), args.mjx_batch, 20, 8)
    fastest_off = max(off["control_steps_per_s"], off_again["control_steps_per_s"])
    result["mjx"] = {"off": off, "on": on, "off_again": off_again,
                     "cost_ratio": fastest_off / on["control_steps_per_s"]}
    print("mjx", result["mjx"]["cost_ratio"], flush=True)
    mixed = Cell.build(parts=PARTS, heightmap=heightmap, sensor_noise_std_n=0.0,
                       sensor_bias_range_n=0.0, **ON)
    result["agreement"] = agreement(mixed)
    print("agreement", result["agreement"], flush=True)
    cells = {wp: Cell.build(wp, heightmap=heightmap, **ON) for wp in PARTS}
    result["classical_depth"] = classical_depth(cells, args.episodes)
    common.save_result(args.out, result)
    print(f"wrote {args.out}/result.json")
    return 0


def render(results: List[dict]) -> List[str]:
    def one(r, data):
        cost = [[f"twin, one episode ({wp})", n3(t["twin_cost_ratio"])]
                for wp, t in data["twin"].items()]
        cost += [[f"BatchTwin, 128 episodes ({wp})", n3(t["batch_twin_cost_ratio"])]
                 for wp, t in data["twin"].items()]
        cost.append([f"MJX, {data['mjx']['on']['batch']} environments (planar)",
                     n3(data["mjx"]["cost_ratio"])])
        agree = [[a["part"], f"{a['rms_over_mean_depth']:.1e}", n3(a["volume_twin_mm3"]),
                  n3(a["volume_mjx_mm3"]), f"{a['twin_volume_over_preston']:.6f}"]
                 for a in data["agreement"]]
        depth = [[wp, c, f"{m['depth_mean_um']:.2f}", n3(m["depth_cv"]),
                  f"{m['gouge_ratio']:.2f}", n3(m["undercut_fraction"]),
                  f"{m['dwell_start_ratio']:.2f}", f"{m['dwell_end_ratio']:.2f}"]
                 for wp, rows in data["classical_depth"].items() for c, m in rows.items()]
        return (["A control period's time with removal on over its time without:", ""]
                + table(["engine", "time ratio"], cost)
                + ["", "MJX against the twin, one zero-dz episode per part family (RMS of the "
                       "grids' difference over the mean depth; volumes in mm^3; the twin's "
                       "volume over k_p sum(F_n v_c dt)):", ""]
                + table(["part", "RMS / mean depth", "volume twin", "volume MJX",
                         "twin / Preston"], agree)
                + ["", "The depth the classical controllers leave, evaluate.py's first episode "
                       "set (steady centre line; target depth = the target force's on flat "
                       "stock):", ""]
                + table(["part", "controller", "mean depth um", "CV", "max / target",
                         "under 80 %", "dwell start", "dwell end"], depth))

    return ["The removal model: [removal.md](removal.md).", ""] + each_result(results, one)


if __name__ == "__main__":
    sys.exit(main())
