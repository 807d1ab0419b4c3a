"""Control steps per second of the twin: one `Twin` against `BatchTwin` (mujoco.batch).

Every figure is a whole control period as evaluate.py runs it (PI control, IK, the surface's
sampling, 10 physics steps) on "evaluation" episodes. The single twin runs episodes one after
another on one thread, as evaluate.py does, and in the same run with the batched surface code
and with the general array code (`arrays.GeneralNumpy`): those ratios survive a noisy host.
Each batch runs as many episodes as it holds, once, after one warm-up episode, on all cores.
"""

import os
import sys
import time
from typing import List

import numpy as np

import common
from page import read, thousands, table, each
from grind_mjx.evaluation import baselines
from grind_mjx.control import classical
from grind_mjx.task import arrays
from grind_mjx.twin.batch_twin import BatchTwin
from grind_mjx.twin.cell import Cell
from grind_mjx.twin.twin import Twin

ABOUT = common.About("The twin's throughput", "the twin's control periods per second, one Twin "
                     "against BatchTwin", command="python bench/twin_throughput.py", minutes=3)


def main(argv=None) -> int:
    parser = common.parser(__doc__, "twin_throughput", "result.json")
    parser.add_argument("--batch-sizes", type=int, nargs="+", default=[32, 128, 512])
    parser.add_argument("--workpiece", default="curved")
    parser.add_argument("--episodes", type=int, default=8,
                        help="episodes of the single twin, one after another")
    args = parser.parse_args(argv)
    cell = Cell.build(args.workpiece)
    cfg, steps = cell.cfg, cell.cfg.episode_steps
    pi = lambda o, m: classical.pi_act(o, m, cfg, classical.PIGains(), np)  # noqa: E731
    params = common.evaluation_episodes(cell, max(args.batch_sizes + [args.episodes]))

    rows, single = [], None
    for label, scalar, general in (("Twin", True, False),
                                   ("Twin, batched surface code", False, False),
                                   ("Twin, general array code", True, True)):
        twin = Twin(cell, scalar_surface=scalar)
        if general:
            twin.xp = arrays.GeneralNumpy()
        twin.rollout(params[0], baselines.stateful(pi, params[0]))  # warm-up
        rates = []
        for p in params[:args.episodes]:
            t0 = time.perf_counter()
            taken = len(twin.rollout(p, baselines.stateful(pi, p))["reward"])
            rates.append(taken / (time.perf_counter() - t0))
        row = {"engine": label, "episodes": args.episodes,
               "control_steps_per_s": round(float(np.median(rates)), 1),
               "best_episode_steps_per_s": round(max(rates), 1)}
        single = single or row["control_steps_per_s"]
        if not scalar or general:
            row["twin_over_this"] = round(single / row["control_steps_per_s"], 2)
        rows.append(row)
        print(f"{label} (one episode at a time): median {row['control_steps_per_s']:,.0f}, "
              f"best {row['best_episode_steps_per_s']:,.0f} control steps/s")
    for n in args.batch_sizes:
        bt = BatchTwin(cell, n)
        bt.run(pi, params[:1])  # warm-up
        t0 = time.perf_counter()
        bt.run(pi, params[:n])
        rate = n * steps / (time.perf_counter() - t0)
        rows.append({"engine": "BatchTwin", "episodes": n, "control_steps_per_s": round(rate, 1),
                     "vs_twin": round(rate / single, 2)})
        print(f"BatchTwin {n:>4} episodes: {rate:,.0f} control steps/s ({rate / single:.1f}x)")
    common.save(args.out, {"date": time.strftime("%Y-%m-%d"), "workpiece": args.workpiece,
                           "cpu_count": os.cpu_count(), "rows": rows})
    return 0


def render(results: List[dict]) -> List[str]:
    def ratio(row):  # the twin's rate over the row's
        if "twin_over_this" in row:
            return f"{row['twin_over_this']:.2f}"
        return f"{1.0 / row['vs_twin']:.2f}" if "vs_twin" in row else "-"

    return ["A single twin's figure is its median episode (episodes one after another, one "
            "thread), beside its best; a batch's is the whole batch. The last column is the "
            "twin's rate over the row's, measured in the same run.", ""] + each(
        results, lambda r: table(
            ["engine", "episodes", "control steps/s", "best episode", "twin / row"],
            [[row["engine"], str(row["episodes"]), thousands(row["control_steps_per_s"]),
              thousands(row["best_episode_steps_per_s"]) if "best_episode_steps_per_s" in row
              else "-", ratio(row)]
             for row in read(r, "result.json")["rows"]]))


if __name__ == "__main__":
    sys.exit(main())
