"""How well `calibrate.py fit` finds a cell: twins with cells drawn at random, each recorded
by the routine (`calibrate.py record --robot twin`) and fitted back.

Each cell draws its stiffness log-uniformly in 800-8,000 N/m, its sensor delay in 0-4 periods,
its noise in 0.02-0.15 N, bias in 0-0.2 N, drift in 0-0.005 N/s and the tool's mass in
0.2-0.5 kg, the parts taking turns. The result holds each cell's truth and fit.
"""

import sys
from typing import List

import numpy as np

import common  # bench/common.py
from page import each_result, table

PARTS = ("planar", "curved", "ridge")

ABOUT = common.About("Fitting a cell", "calibrate.py's fit against twins with random cells",
                     command="python bench/calibration.py", minutes=0.5)


def main(argv=None) -> int:
    parser = common.parser(__doc__, "calibration")
    parser.add_argument("--cells", type=int, default=16)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    from grind_mjx.calibration import fit, record
    from grind_mjx.deploy import plan as plans
    from grind_mjx.deploy.twin_robot import TwinRobot
    from grind_mjx.task.config import CellConfig
    from grind_mjx.twin.cell import Cell

    rng = np.random.default_rng(args.seed)
    cells = []
    for i in range(args.cells):
        k = float(np.exp(rng.uniform(np.log(800.0), np.log(8000.0))))
        cfg = CellConfig(stiffness_range_n_per_m=(k, k), initial_offset_range_m=0.002,
                         sensor_delay_range_steps=(int(rng.integers(0, 5)),) * 2,
                         sensor_noise_std_n=float(rng.uniform(0.02, 0.15)),
                         sensor_bias_range_n=float(rng.uniform(0.0, 0.2)),
                         sensor_drift_range_n_per_s=float(rng.uniform(0.0, 0.005)))
        part = PARTS[i % len(PARTS)]
        cell = Cell.build(part, cfg)
        params = common.evaluation_episodes(cell, 1, seed=args.seed + i)[0]
        mass = float(rng.uniform(0.2, 0.5))
        rec = record.record(plans.plan_for(cfg, cell, part),
                            TwinRobot(cell, params, seed=i, tool_mass_kg=mass), seed=i)
        found = fit.fit(rec).values
        cells.append({
            "part": part, "true": {"stiffness_n_per_m": k, "sensor_delay_steps": int(params.sensor_delay_steps),
                     "sensor_noise_std_n": cfg.sensor_noise_std_n, "tool_mass_kg": mass,
                     "sensor_bias_n": np.asarray(params.sensor_bias[:3]).tolist()},
            "fitted": {key: found[key] for key in ("stiffness_n_per_m", "sensor_delay_steps",
                                                   "sensor_noise_std_n", "tool_mass_kg")}
            | {"sensor_bias_n": found["sensor_bias_n"][:3]}})

    def worst_pct(key):
        return 100 * max(abs(c["fitted"][key] / c["true"][key] - 1) for c in cells)

    common.save(args.out, {"cells": cells, "largest_error": {
        "stiffness_pct": worst_pct("stiffness_n_per_m"),
        "noise_std_pct": worst_pct("sensor_noise_std_n"),
        "tool_mass_pct": worst_pct("tool_mass_kg"),
        "bias_n": max(float(np.abs(np.subtract(c["fitted"]["sensor_bias_n"],
                                               c["true"]["sensor_bias_n"])).max())
                      for c in cells),
        "delays_wrong": sum(c["fitted"]["sensor_delay_steps"] != c["true"]["sensor_delay_steps"]
                            for c in cells)}})
    return 0


def render(results: List[dict]) -> List[str]:
    def one(r, data):
        e = data["largest_error"]
        return table(["cells", "stiffness", "delay", "noise std", "force bias", "tool mass"],
                     [[str(len(data["cells"])), f"{e['stiffness_pct']:.1f} %",
                       f"{e['delays_wrong']} wrong", f"{e['noise_std_pct']:.1f} %",
                       f"{e['bias_n']:.3f} N", f"{e['tool_mass_pct']:.1f} %"]])

    return ["`calibrate.py fit` against twins whose cells are drawn at random "
            "([real-cell.md](real-cell.md)): the largest error over the cells.", ""] + \
        each_result(results, one)


if __name__ == "__main__":
    sys.exit(main())
