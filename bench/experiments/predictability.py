"""How far ahead the force a part puts on the head can be predicted: a reference for the
sweep's bars, not a controller (numpy only).

    python bench/experiments/predictability.py                       # 300, 1,687, 30,000 N/m, every family
    python bench/experiments/predictability.py --stiffness 300 9487 --workpieces procedural

The model (the disturbance, the least-squares predictor and what is reported) is
`grind_mjx.evaluation.predictability`: how well the best *linear* predictor knows the part's
push where each dz acts, on the sweep's own episodes. Writes
bench/results/predictability/<date-time>/result.json.
"""

import argparse
from typing import Dict, List
import os
import sys
import time


sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # bench/
import common  # noqa: E402  (bench/common.py; puts the repository on the path)

ROOT = common.ROOT

from grind_mjx.evaluation import twin_eval  # noqa: E402
from grind_mjx.evaluation.predictability import predict_point  # noqa: E402
from grind_mjx.training import presets  # noqa: E402
from grind_mjx.twin.cell import Cell  # noqa: E402
from common import read, n3, thousands, table, each, FAMILY  # noqa: E402

TITLE = "What the sensor allows"
DESCRIPTION = "how well the part's push can be predicted where each dz acts, by sensor delay"
COMMAND = "python bench/experiments/predictability.py"
MINUTES = 1

def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--preset", default="adaptive", help="the preset whose cell and "
                        "sensor the episodes come from")
    parser.add_argument("--workpieces", nargs="+", default=["planar", "curved", "procedural"])
    parser.add_argument("--stiffness", nargs="+", default=["300", "1687", "30000"],
                        help="sweep points (N/m)")
    parser.add_argument("--delays", nargs="+", type=int, default=[0, 1, 2],
                        help="sensor delays (control periods)")
    parser.add_argument("--history", type=int, default=8, help="readings the predictor sees")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", help="the result file (default: a new folder under bench/results/predictability/)",
                        default=os.path.join(common.default_dir("predictability"), "result.json"))
    args = parser.parse_args(argv)
    env_cfg, _ = presets.get(args.preset).configs()
    stiffness = twin_eval.parse_sweep(args.stiffness)
    if args.history < 1 or any(d < 0 for d in args.delays):
        parser.error("--history must be >= 1 and every --delays value >= 0")
    start = time.perf_counter()
    out = {"preset": args.preset, "history": args.history, "seed": args.seed,
           "episodes_per_point": twin_eval.SWEEP_EPISODES, "points": {}}
    for wp in args.workpieces:
        cell = Cell.build(wp, env_cfg)
        for k in stiffness:
            point = predict_point(cell, k, args.delays, args.history, args.seed)
            out["points"][f"{wp}@{k:g}"] = point
            by_delay = " / ".join(f"{point[f'delay_{d}']['mean_abs_err_n']:.3f}"
                                  for d in args.delays)
            print(f"{wp:10s} {k:8.0f} N/m  push {point['push_peak_to_peak_n']:7.2f} N p-p  "
                  f"mean|F-Ft| by delay {by_delay} N")
    out["wall_s"] = time.perf_counter() - start
    common.save(args.out, out)
    print(f"wrote {args.out} ({out['wall_s']:.0f} s)")
    return 0



# ---------------------------------------------------------------------------------------------
# THE RESULTS PAGE


def render(results: List[dict]) -> List[str]:
    def one(r):
        points = read(r, "result.json")["points"]
        delays = sorted(k for k in next(iter(points.values())) if k.startswith("delay_"))
        rows = []
        for name, p in points.items():
            wp, k = name.split("@")
            rows.append([f"{FAMILY.get(wp, wp)}, {thousands(float(k))} N/m",
                         f"{p['push_peak_to_peak_n']:.1f}"]
                        + [n3(p[d]["mean_abs_err_n"]) for d in delays])
        return table(["part", "push, peak to peak, N", *(d.replace("_", " ") for d in delays)],
                     rows)

    return ["How well the part's push can be known where each dz acts (the least-squares "
            "linear predictor, plus the sensor's true bias and drift): mean \\|F - F_target\\| "
            "(N) by sensor delay in control periods. A reference for the bars, not a bound.",
            ""] + each(results, one)


if __name__ == "__main__":
    sys.exit(main())
