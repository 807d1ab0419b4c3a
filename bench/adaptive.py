"""The adaptive preset: one policy for 300-30,000 N/m, trained and judged in the twin.

Runs `train.py --preset adaptive` (unless --evaluate-only), then evaluate.py's stiffness sweep
and sensor delays on planar, curved and random parts; keeps the run's summary.json and
progress.csv and evaluate.py's report as eval.json.
"""

import os
import shutil
import sys
from typing import List

import common  # bench/common.py
from page import each, n3, read, table, FAMILY
from default_evaluation import evaluate, evaluation_tables

ABOUT = common.About("The adaptive preset", "train.py --preset adaptive, then evaluate.py's sweep "
                     "over 300-30,000 N/m", command="python bench/adaptive.py", minutes=32)
EVALUATE = ["--workpieces", "planar", "curved", "procedural", "--sensor-delays"]


def main(argv=None) -> int:
    parser = common.parser(__doc__, "adaptive")
    parser.add_argument("--run-dir", default="runs/adaptive")
    parser.add_argument("--evaluate-only", action="store_true", help="the run is trained")
    parser.add_argument("train_args", nargs="*", help="more train.py flags (after --)")
    args = parser.parse_args(argv)
    times = {}
    if not args.evaluate_only:
        times["train_command_wall_s"] = common.run_timed(
            ["python", "train.py", "--preset", "adaptive", "--run-dir", args.run_dir,
             *args.train_args])
    times["evaluate_command_wall_s"] = evaluate(os.path.join(args.run_dir, "policy.npz"),
                                                args.out, EVALUATE)
    for name in ("summary.json", "progress.csv"):
        shutil.copy(os.path.join(common.ROOT, args.run_dir, name), args.out)
    common.save(args.out, times)
    return 0


def render(results: List[dict]) -> List[str]:
    lines = ["`python train.py --preset adaptive`: one policy for 300-30,000 N/m, evaluated "
             "by `evaluate.py` in the twin. The worst sweep point per part family, PPO "
             "against the scheduled PI (told the stiffness):", ""]
    rows = []
    for r in results:
        report = read(r, "eval.json")
        twin = [row for row in report["sweep"] if row["engine"] == "twin"]
        cells = []
        for w in report["scenarios"]:
            pts = [row for row in twin if row["workpiece"] == w]
            cells.append(f"{n3(max(p['ppo']['mean_abs_err_n'] for p in pts))} / "
                         f"{n3(max(p['scheduled_pi']['mean_abs_err_n'] for p in pts))}")
        rows.append([r["meta"]["variant"], *cells])
    families = list(read(results[0], "eval.json")["scenarios"])
    lines += table(["variant", *(FAMILY.get(w, w) for w in families)], rows) + [""]
    return lines + each(results, lambda r: [f"**{r['meta']['variant']}**", ""]
                        + evaluation_tables(read(r, "eval.json")))


if __name__ == "__main__":
    sys.exit(main())
