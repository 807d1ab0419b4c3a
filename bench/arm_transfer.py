"""Transfer across arms: policies trained on one arm (or on a randomised one), judged on both.

Trains each policy of POLICIES not read from --runs-root with the default run's settings (or
--preset): the Panda-like arm, the UR5e-class arm, and the Panda-like arm with its servo gains
and joint damping drawn per episode. Then evaluates each on both built-in arms in the twin:
the nominal episode sets and the sweep's episodes at --sweep. Writes transfer.json (per policy
and arm, METRICS of every controller) and result.json (the times).
"""

import json
import os
import shutil
import sys
from typing import List

import common
from page import read, n3, table, each

ABOUT = common.About("Transfer across arms", "policies trained on one arm (or a randomised one), "
                     "judged in the twin on both built-in arms",
                     command="python bench/arm_transfer.py", minutes=20)

ARMS = ("panda", "ur5e")
RANDOMISED_GAINS = (0.4, 1.6)
"""The randomised policy's servo-gain factor: the Panda-like arm's TCP stiffness from 19 to
77 kN/m, around the UR5e-class arm's 29 kN/m."""
RANDOMISED_DAMPING = (0.5, 2.0)
POLICIES = {
    "panda": [],
    "ur5e": ["--env.robot.builtin", "ur5e"],
    "randomised": ["--env.robot.servo_gain_scale_range", *map(str, RANDOMISED_GAINS),
                   "--env.robot.joint_damping_scale_range", *map(str, RANDOMISED_DAMPING)],
}
METRICS = ("mean_abs_err_n", "terminated_frac", "peak_force_n", "mean_abs_ddz_um",
           "rms_action_rate")
"""What the table keeps of each controller: the force error, the safety hits, the peak force
and the smoothness of the press (mean |d dz| per period, the action's rate)."""


def _summary(report: dict) -> dict:
    """The nominal scenarios and the sweep rows of an evaluate.py report, METRICS only."""
    keep = lambda row: {c: {m: row[c][m] for m in METRICS} for c in row  # noqa: E731
                        if isinstance(row[c], dict) and "mean_abs_err_n" in row[c]}
    return {"nominal": {part: keep(row) for part, row in report["scenarios"].items()},
            "sweep": [{"workpiece": r["workpiece"], "stiffness_n_per_m": r["stiffness_n_per_m"],
                       **keep(r)} for r in report["sweep"]]}


def main(argv=None) -> int:
    parser = common.parser(__doc__, "arm_transfer")
    parser.add_argument("--train", nargs="*", default=list(POLICIES), choices=list(POLICIES),
                        help="the policies to train; the others are read from --runs-root")
    parser.add_argument("--runs-root", default=os.path.join("runs", "arm-transfer"))
    parser.add_argument("--sweep", nargs="+", default=["300", "1000", "2000", "4000", "30000"])
    parser.add_argument("--preset", default=None, help="train.py's preset (default: none)")
    parser.add_argument("--workpieces", nargs="+", default=None,
                        help="evaluate.py's parts (default: the policy's own)")
    args = parser.parse_args(argv)
    times, table = {}, {}
    preset = ["--preset", args.preset] if args.preset else []
    parts = ["--workpieces", *args.workpieces] if args.workpieces else []
    for name in POLICIES:
        run_dir = os.path.join(args.runs_root, name)
        if name not in args.train and not os.path.exists(os.path.join(common.ROOT, run_dir)):
            continue  # neither trained here nor there to read
        if name in args.train:
            if os.path.exists(run_dir):
                shutil.rmtree(run_dir)
            times[f"train_{name}_s"] = common.run_timed(
                ["python", "train.py", "--run-dir", run_dir, *preset, *POLICIES[name]])
        trained_summary = common.read_json(os.path.join(common.ROOT, run_dir, "summary.json"))
        table[name] = {"trained_flags": POLICIES[name], "training_summary": trained_summary}
        for arm in ARMS:
            eval_dir = os.path.join(run_dir, f"eval_{arm}")
            times[f"evaluate_{name}_on_{arm}_s"] = common.run_timed(
                ["python", "evaluate.py", "--policy", os.path.join(run_dir, "policy.npz"),
                 "--out", eval_dir, "--no-mjx", "--removal", "off", "--sweep-stiffness",
                 *args.sweep, *parts, "--env.robot.builtin", arm])
            table[name][arm] = _summary(common.read_json(
                os.path.join(common.ROOT, eval_dir, "report.json")))
    os.makedirs(args.out, exist_ok=True)
    common.save(os.path.join(args.out, "transfer.json"), table)
    common.save(args.out, {**times, "trained_here": args.train, "preset": args.preset,
                 "sweep_n_per_m": [float(k) for k in args.sweep],
                 "randomised_gain_scale": RANDOMISED_GAINS,
                 "randomised_damping_scale": RANDOMISED_DAMPING})
    print(json.dumps(times))
    return 0


def render(results: List[dict]) -> List[str]:
    def cells(m):
        return [n3(m["ppo"]["mean_abs_err_n"]), n3(m["pi"]["mean_abs_err_n"]),
                n3(m["none"]["mean_abs_err_n"]), f"{m['ppo']['terminated_frac']:.2f}",
                f"{m['ppo']['mean_abs_ddz_um']:.1f}"]

    def one(r):
        data = read(r, "transfer.json")
        header = ["PPO N", "PI N", "none N", "PPO safety stops", "PPO mean abs ddz um"]
        nominal = [[trained, judged, part] + cells(m) for trained, row in data.items()
                   for judged in ("panda", "ur5e") if judged in row
                   for part, m in row[judged]["nominal"].items()]
        sweep = [[trained, judged, f"{x['workpiece']}, {x['stiffness_n_per_m']:.0f}"] + cells(x)
                 for trained, row in data.items() for judged in ("panda", "ur5e")
                 if judged in row for x in row[judged]["sweep"]]
        return (["evaluate.py's first episode set on each arm as built (mean abs force error; "
                 "safety stops: the fraction of episodes the safety limit ended):", ""]
                + table(["trained on", "judged on", "part"] + header, nominal)
                + ["", "The sweep's episodes by stiffness (N/m):", ""]
                + table(["trained on", "judged on", "part, N/m"] + header, sweep))

    return ["Policies trained with the default run's settings on one arm, or on the "
            "Panda-like arm with randomised servo gains and joint damping "
            "([robots.md](robots.md)), judged in the twin on both built-in arms:", ""] + each(
                results, one)


if __name__ == "__main__":
    sys.exit(main())
