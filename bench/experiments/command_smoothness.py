"""How smooth each controller's press is, in the twin: the change of dz between control periods.

    python bench/experiments/command_smoothness.py --policy runs/<run>/policy.npz [--policy ...]

Every controller (fixed PI, scheduled PI, each policy) meets the same `sweep` episodes of the
evaluation at each stiffness, on each part family, with the first policy's sensor. Reports
mean |F - F_target| and mean / 99th-percentile |dz_t - dz_(t-1)| after the first policy's
settling time, 0.5 s by default (`twin_eval.twin_metrics`, as evaluate.py's report); writes
bench/results/command_smoothness.json.
"""

import argparse
from typing import Dict, List
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # bench/
import common  # noqa: E402  (bench/common.py; puts the repository on the path)

ROOT = common.ROOT

from grind_mjx.evaluation import baselines, policy_config, twin_eval  # noqa: E402
from grind_mjx.control import classical
from grind_mjx.task import metrics
from grind_mjx import policy_io
from grind_mjx.twin.cell import Cell  # noqa: E402
from common import read, n3, thousands, table, each, FAMILY  # noqa: E402

TITLE = "Smoothness of the press"
DESCRIPTION = "the change of dz between control periods per controller, in the twin"
COMMAND = "python bench/experiments/command_smoothness.py --policy RUN/policy.npz"
MINUTES = 1


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--policy", action="append", required=True,
                        help="a policy.npz (repeat to compare several)")
    parser.add_argument("--workpieces", nargs="+", default=["planar", "curved", "procedural"])
    parser.add_argument("--stiffness", nargs="+", type=float, default=[300.0, 1687.0, 30000.0],
                        help="N/m")
    parser.add_argument("--episodes", type=int, default=32, help="per point")
    parser.add_argument("--out", help="the result file (default: a new folder under bench/results/command_smoothness/)",
                        default=os.path.join(common.default_dir("command_smoothness"), "result.json"))
    args = parser.parse_args(argv)
    policies = {path: policy_io.load(path) for path in args.policy}
    first = next(iter(policies.values()))
    cfg, scoring = policy_config.env_config_for(first), policy_config.Scoring.of(first)
    refs = classical.controller_table(cfg, classical.PIGains(), first, np)
    acts = {"pi": refs["pi"], "scheduled_pi": refs["scheduled_pi"],
            **{path: (lambda o, m, p=p: (p(o), m)) for path, p in policies.items()}}
    t0, rows = time.time(), []
    for wp in args.workpieces:
        cell = Cell.build(wp, cfg)
        for k in args.stiffness:
            params = twin_eval.sweep_episodes(cell, k, seed=0, count=args.episodes)
            for name, act in acts.items():
                m = twin_eval.twin_metrics(baselines.run_episode_traces(cell, act, params, seed=0),
                                            params, cfg, scoring)
                rows.append({"workpiece": wp, "stiffness_n_per_m": k, "controller": name,
                             **{key: m[key] for key in ("mean_abs_err_n",
                                                        *metrics.COMMAND_RATE_KEYS)}})
                print(f"{wp:10s} {k:8.0f} N/m  {name:40s}  |F-Ft| {m['mean_abs_err_n']:.3f} N"
                      f"  |ddz| {m['mean_abs_ddz_um']:6.2f} um (p99 "
                      f"{m['p99_abs_ddz_um']:6.2f})", flush=True)
    out = {"date": time.strftime("%Y-%m-%d %H:%M"), "wall_s": round(time.time() - t0, 1),
           "episodes_per_point": args.episodes, "rows": rows}
    common.save(args.out, out)
    print(f"wrote {args.out} ({out['wall_s']} s)")
    return 0



# ---------------------------------------------------------------------------------------------
# THE RESULTS PAGE


def _controller_name(row: dict) -> str:
    """A row's controller; a policy is named by its run directory."""
    name = row["controller"]
    return os.path.basename(os.path.dirname(name)) if name.endswith(".npz") else name


def render(results: List[dict]) -> List[str]:
    def one(r):
        rows = read(r, "result.json")["rows"]
        names = list(dict.fromkeys(_controller_name(row) for row in rows))
        cells: Dict[tuple, Dict[str, str]] = {}
        for row in rows:
            key = (FAMILY.get(row["workpiece"], row["workpiece"]), row["stiffness_n_per_m"])
            cells.setdefault(key, {})[_controller_name(row)] = (
                f"{n3(row['mean_abs_err_n'])} N, {row['mean_abs_ddz_um']:.1f} um")
        return table(["part, N/m", *names],
                     [[f"{part}, {thousands(k)}"] + [c.get(n, "-") for n in names]
                      for (part, k), c in cells.items()])

    return ["The force error (N) and how much the press changes between control periods "
            "(mean \\|dz_t - dz_(t-1)\\| after settling, um), per controller:", ""] + each(
                results, one)


if __name__ == "__main__":
    sys.exit(main())
