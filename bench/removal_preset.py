"""Grinding to depth: `train.py --preset removal`, cold, then evaluate.py on its policy.

Trains with a fresh compilation cache, then evaluates the policy in the twin, removal on, at
the sweep's stiffnesses, beside no control and the fixed and scheduled PI at the target force
and, with --compare-policy, a force policy on the same episodes. Keeps summary.json, eval.json
(evaluate's report.json), the depth figures and result.json (the times).
"""

import glob
import json
import os
import shutil
import sys
import tempfile
from typing import List

import common
from page import read, n3, duration, table, each
from grind_mjx.evaluation import removal_metrics

CONSTANT_FORCE = removal_metrics.CONSTANT_FORCE_CONTROLLERS
"""The constant-force controllers a removal policy is judged against: the PIs, and the compared
force policy where the evaluation ran one (evaluate.py --compare-policy)."""

ABOUT = common.About("Grinding to depth", "train.py --preset removal, cold, then evaluate.py's "
                     "depth figures and the depth goals", command="python bench/removal_preset.py",
                     minutes=16)


def main(argv=None) -> int:
    parser = common.parser(__doc__, "removal_preset")
    parser.add_argument("--run-dir", default=os.path.join("runs", "removal-preset"))
    parser.add_argument("--sweep", nargs="+", default=["1000", "2000", "4000"])
    parser.add_argument("--evaluate-only", action="store_true",
                        help="evaluate the policy already in --run-dir again, keeping the "
                             "training time and flags of --out's result.json")
    parser.add_argument("--compare-policy", default=None, metavar="POLICY",
                        help="a force policy (the default run's policy.npz) evaluated beside "
                             "the others on the same episodes (evaluate.py --compare-policy)")
    parser.add_argument("train_args", nargs="*", help="arguments for train.py (after --)")
    args = parser.parse_args(argv)
    extra = args.train_args
    env = {**os.environ, "GRIND_MJX_CACHE": tempfile.mkdtemp(prefix="grind-cache-")}
    if args.evaluate_only:
        trained = common.read_json(os.path.join(args.out, "result.json"))
        train_s, extra = trained["train_command_wall_s"], trained.get("extra_flags", extra)
    else:
        if os.path.exists(args.run_dir):
            shutil.rmtree(args.run_dir)
        train_s = common.run_timed(["python", "train.py", "--preset", "removal", "--run-dir",
                                    args.run_dir, *extra], env=env)
    eval_dir = os.path.join(args.run_dir, "eval")
    eval_s = common.run_timed(
        ["python", "evaluate.py", "--policy", os.path.join(args.run_dir, "policy.npz"), "--out",
         eval_dir, "--sweep-stiffness", *args.sweep, "--no-mjx",
         *(["--compare-policy", args.compare_policy] if args.compare_policy else [])], env=env)
    os.makedirs(args.out, exist_ok=True)
    shutil.copy(os.path.join(args.run_dir, "summary.json"), os.path.join(args.out, "summary.json"))
    shutil.copy(os.path.join(eval_dir, "report.json"), os.path.join(args.out, "eval.json"))
    for figure in glob.glob(os.path.join(eval_dir, "removal_*.png")):
        shutil.copy(figure, args.out)
    result = {"train_command_wall_s": train_s, "evaluate_wall_s": eval_s,
              "extra_flags": extra, "sweep_n_per_m": [float(k) for k in args.sweep],
              "compare_policy": args.compare_policy}
    common.save(args.out, result)
    print(json.dumps(result))
    return 0


def render(results: List[dict]) -> List[str]:
    def row(label, m):
        r = m["removal"]
        return [label, n3(m["mean_abs_err_n"]), f"{r['depth_mean_um']:.2f}", n3(r["depth_cv"]),
                f"{r['gouge_ratio']:.2f}", f"{r['peak_ratio']:.2f}",
                f"{r['dwell_start_ratio']:.2f}", f"{r['dwell_end_ratio']:.2f}"]

    def one(r):
        times = read(r, "result.json")
        report = read(r, "eval.json")
        header = ["part, controller", "mean abs F err N", "mean depth um", "CV", "max / h*",
                  "peak / h*", "dwell start", "dwell end"]
        lines = [f"`train.py --preset removal`, cold: {duration(times['train_command_wall_s'])}."
                 " evaluate.py's first episode set, removal on, the target depth "
                 f"{next(iter(next(iter(report['scenarios'].values())).values()))['removal']['target_depth_um']:.2f} um:", ""]
        lines += table(header, [row(f"{wp}, {c}", m) for wp, rows in report["scenarios"].items()
                                for c, m in rows.items()])
        sweep = [x for x in report["sweep"] if x["engine"] == "twin"]
        if sweep:
            lines += ["", "The sweep's episodes (twin), by stiffness:", ""]
            lines += table(["part, controller, N/m"] + header[1:],
                           [row(f"{x['workpiece']}, {c}, {x['stiffness_n_per_m']:.0f}", x[c])
                            for x in sweep for c in (*CONSTANT_FORCE, "ppo") if c in x])
            lines += depth_goals(sweep)
        return lines

    def depth_goals(sweep):
        """The removal policy against the depth goals, on the sweep's rows at each stiffness."""
        rows = []
        for x in sweep:
            if x["workpiece"] not in ("curved", "procedural"):
                continue
            g = removal_metrics.depth_goals({c: x[c]["removal"] for c in (*CONSTANT_FORCE, "ppo")
                                             if c in x})
            met = [g["cv_met"], g["peak_met"], g["dwell_met"]]
            rows.append([f"{x['workpiece']}, {x['stiffness_n_per_m']:.0f}",
                         # two significant figures: the curved part's CVs are a few thousandths
                         f"{g['depth_cv']:.2g} (<= {g['depth_cv_limit']:.2g})",
                         f"{g['peak_ratio']:.2f}",
                         f"{g['dwell_start_ratio']:.2f} / {g['dwell_end_ratio']:.2f}",
                         "met" if g["met"] else "missed: " + ", ".join(
                             name for name, ok in zip(("CV", "peak", "dwell"), met) if not ok)])
        return (["", "The removal policy against the depth goals, on the sweep's episodes: the "
                     "centre line's CV at most 3 % and at most half the best constant-force "
                     "controller's (the PIs, and the compared force policy where there is one), "
                     "no point "
                     "deeper than 1.2 h* (the worst episode), both ends' deepest points within "
                     "10 % of the steady depth, either way:", ""]
                + table(["part, N/m", "CV (goal)", "peak / h*", "dwell start / end",
                         "verdict"], rows))

    return ["The removal preset ([removal.md](removal.md#grinding-to-depth)) against no "
            "control, the fixed and scheduled PI at the target force and, where the row says "
            "compared, the default run's force policy (`evaluate.py --compare-policy`). Each "
            "result uses its "
            "own run's cell (its start and observation); a policy that aims at the force for "
            "the depth is off the target force by design, so its force error is large:", ""
            ] + each(results, one)


if __name__ == "__main__":
    sys.exit(main())
