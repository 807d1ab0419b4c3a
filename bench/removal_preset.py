"""Grinding to depth: `train.py --preset removal`, cold, then evaluate.py on its policy.

    python bench/removal_preset.py [--run-dir runs/removal-preset] [--sweep 1000 2000 4000]
        [--out bench/results/removal_preset/<date>/] [--evaluate-only]
        [--compare-policy RUN/policy.npz] [-- TRAIN.PY FLAGS]

Trains with a fresh compilation cache (the command's wall time is the cold figure), then
evaluates the policy in the twin, removal on, on planar, curved and random parts at the sweep's
stiffnesses, beside no control and the fixed and scheduled PI (all at the target force, the
force whose flat-stock depth is the target depth), and with --compare-policy a force policy
(the default run's) reading its own observation. Writes summary.json, eval.json (evaluate's
report.json) and result.json (the times) to the results folder.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import record  # noqa: E402  (bench/record.py: where results go, and their metadata)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--run-dir", default=os.path.join("runs", "removal-preset"))
    parser.add_argument("--sweep", nargs="+", default=["1000", "2000", "4000"])
    parser.add_argument("--out", default=record.default_dir("removal_preset"))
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
        with open(os.path.join(args.out, "result.json")) as f:
            trained = json.load(f)
        train_s, extra = trained["train_command_wall_s"], trained.get("extra_flags", extra)
    else:
        if os.path.exists(args.run_dir):
            shutil.rmtree(args.run_dir)
        t0 = time.time()
        subprocess.run([sys.executable, "train.py", "--preset", "removal", "--run-dir",
                        args.run_dir, *extra], check=True, env=env, cwd=record.ROOT)
        train_s = time.time() - t0
    t0 = time.time()
    eval_dir = os.path.join(args.run_dir, "eval")
    subprocess.run([sys.executable, "evaluate.py", "--policy",
                    os.path.join(args.run_dir, "policy.npz"), "--out", eval_dir,
                    "--sweep-stiffness", *args.sweep, "--no-mjx",
                    *(["--compare-policy", args.compare_policy] if args.compare_policy else [])],
                   check=True, env=env, cwd=record.ROOT)
    eval_s = time.time() - t0
    os.makedirs(args.out, exist_ok=True)
    shutil.copy(os.path.join(args.run_dir, "summary.json"), os.path.join(args.out, "summary.json"))
    shutil.copy(os.path.join(eval_dir, "report.json"), os.path.join(args.out, "eval.json"))
    for part in ("planar", "curved", "procedural"):
        figure = os.path.join(eval_dir, f"removal_{part}.png")
        if os.path.exists(figure):
            shutil.copy(figure, os.path.join(args.out, f"removal_{part}.png"))
    result = {"train_command_wall_s": train_s, "evaluate_wall_s": eval_s,
              "extra_flags": extra, "sweep_n_per_m": [float(k) for k in args.sweep],
              "compare_policy": args.compare_policy}
    record.save(os.path.join(args.out, "result.json"), result)
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
