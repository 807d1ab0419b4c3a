"""A user's MJCF arm through the whole path: build, train with the default run's settings,
evaluate in the twin.

The flags after -- go to train.py (--env.robot.flange and the rest); evaluate.py reads them
from the policy. Keeps the quality bar, the twin's errors and a copy of the arm's MJCF.
"""

import json
import os
import shutil
import sys
from typing import List

import common
from page import n3, duration, table, each_result

ABOUT = common.About("A user's arm", "a user's MJCF arm through train.py and evaluate.py",
                     command="python bench/user_arm.py --mjcf ARM.xml", minutes=6)


def main(argv=None) -> int:
    parser = common.parser(__doc__, "user_arm")
    parser.add_argument("--mjcf", required=True, help="the user's arm")
    parser.add_argument("--run-dir", default=os.path.join("runs", "user-arm"))
    parser.add_argument("train_args", nargs="*",
                        help="train.py's flags for the arm, e.g. --env.robot.flange (after --)")
    args = parser.parse_args(argv)
    env_flags = args.train_args
    flags = ["--env.robot.mjcf", os.path.abspath(args.mjcf), *env_flags]
    if os.path.exists(args.run_dir):
        shutil.rmtree(args.run_dir)
    train_s = common.run_timed(["python", "train.py", "--run-dir", args.run_dir, *flags])
    eval_dir = os.path.join(args.run_dir, "eval")
    eval_s = common.run_timed(["python", "evaluate.py", "--policy",
                               os.path.join(args.run_dir, "policy.npz"), "--out", eval_dir,
                               "--no-mjx", "--removal", "off"])
    summary = common.read_json(os.path.join(common.ROOT, args.run_dir, "summary.json"))
    report = common.read_json(os.path.join(common.ROOT, eval_dir, "report.json"))
    twin = {part: {c: row[c]["mean_abs_err_n"] for c in ("ppo", "pi", "none")}
            for part, row in report["scenarios"].items()}
    os.makedirs(args.out, exist_ok=True)
    shutil.copy(args.mjcf, os.path.join(args.out, os.path.basename(args.mjcf)))
    result = {"mjcf": os.path.basename(args.mjcf), "flags": env_flags,
              "train_command_wall_s": train_s, "evaluate_wall_s": eval_s,
              "quality_bar": summary["quality_bar"], "twin_mean_abs_err_n": twin,
              "met": all(q["met"] for q in summary["quality_bar"].values())
              and all(t["ppo"] <= 0.2 and t["none"] >= 5 * t["ppo"] for t in twin.values())}
    common.save(args.out, result)
    print(json.dumps(result, indent=1))
    return 0


def render(results: List[dict]) -> List[str]:
    def one(r, data):
        rows = [[part, n3(data["quality_bar"][part]["ppo_mean_abs_err_n"]), n3(t["ppo"]),
                 n3(t["pi"]), n3(t["none"])] for part, t in data["twin_mean_abs_err_n"].items()]
        return ([f"`{data['mjcf']}` (in the data folder), `{' '.join(data['flags'])}`: trained "
                 f"in {duration(data['train_command_wall_s'])}; the default run's bar "
                 f"{'met' if data['met'] else 'missed'}.", ""]
                + table(["part", "MJX summary PPO N", "twin PPO N", "twin PI N", "twin none N"],
                        rows))

    return ["A user's MJCF arm that no test uses, through `train.py --env.robot.mjcf` and "
            "`evaluate.py` (mean abs force error on evaluate.py's first episode set):", ""] + \
        each_result(results, one)


if __name__ == "__main__":
    sys.exit(main())
