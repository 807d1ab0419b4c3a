"""The quality bar, checked: run the default training (or read a finished run) and exit 1 if
the bar is missed.

    python bench/quality_bar.py                       # python train.py into runs/quality-bar-<time>
    python bench/quality_bar.py --run runs/<run>      # check a finished run's summary.json
    python bench/quality_bar.py -- --ppo.seed 1       # extra train.py arguments after --

The bar, per workpiece, on the run's held-out summary episodes in MJX (`summary.json`): PPO's
mean |F - F_target| after settling <= the band (ppo.band_n, 0.2 N by default) and no control
at least 5x worse. Prints one line per workpiece and writes the verdict as JSON (`--out`,
default bench/results/quality_bar/<date-time>/quality_bar.json) and, for a run it launched,
bench/time_to_quality.py's split of the time beside it. Exit code 0: met on every workpiece;
1: missed; 2: the run failed or has no summary.
"""

import argparse
import json
import os
import subprocess
import sys
import time

import record  # bench/record.py: where results go, and their metadata
import time_to_quality

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--run", default=None, help="a finished run directory to check")
    parser.add_argument("--out", help="the result file (default: a new folder under bench/results/quality_bar/)",
                        default=os.path.join(record.default_dir("quality_bar"), "quality_bar.json"))
    parser.add_argument("train_args", nargs="*", help="arguments for train.py (after --)")
    args = parser.parse_args(argv)
    run_dir, wall_s, t0 = args.run, None, None
    if run_dir is None:
        run_dir = os.path.join(ROOT, "runs", time.strftime("quality-bar-%Y%m%d-%H%M%S"))
        t0 = time.time()
        done = subprocess.run([sys.executable, os.path.join(ROOT, "train.py"), "--run-dir",
                               run_dir, *args.train_args], cwd=ROOT)
        wall_s = time.time() - t0
        if done.returncode != 0:
            print(f"train.py failed (exit {done.returncode})", file=sys.stderr)
            return 2
    try:
        with open(os.path.join(run_dir, "summary.json")) as f:
            summary = json.load(f)
    except (OSError, json.JSONDecodeError) as exc:
        print(f"{run_dir}: no readable summary.json ({exc})", file=sys.stderr)
        return 2
    bar = summary["quality_bar"]
    for wp, b in bar.items():
        print(f"{wp:>8}: ppo mean|F-Ft| {b['ppo_mean_abs_err_n']:.3f} N (limit {b['limit_n']} N), "
              f"no control {b['none_over_ppo']:.0f}x worse: {'met' if b['met'] else 'MISSED'}")
    met = all(b["met"] for b in bar.values())
    verdict = {"run_dir": os.path.relpath(run_dir, ROOT), "met": met,
               "command_wall_s": wall_s, "command_start_unix": t0,
               "train_wall_s": summary.get("train_wall_s"),
               "trained_env_steps": summary.get("trained_env_steps"),
               "date": time.strftime("%Y-%m-%d"), "quality_bar": bar}
    folder = os.path.dirname(os.path.abspath(args.out))
    os.makedirs(folder, exist_ok=True)
    with open(args.out, "w") as f:
        json.dump(verdict, f, indent=2)
    if t0 is not None:
        time_to_quality.main([run_dir, "--command", args.out,
                              "--out", os.path.join(folder, "time_to_quality.json")])
    record.write_meta(folder)
    print(f"quality bar {'met' if met else 'MISSED'} ({run_dir})")
    return 0 if met else 1


if __name__ == "__main__":
    sys.exit(main())
