"""Time to quality of a training run: when did the validation error first meet each band?

    python bench/time_to_quality.py runs/<run> [--bands 0.3 0.2] [--command QUALITY_BAR_JSON]
        [--throughput THROUGHPUT_JSON] [--out TIME_TO_QUALITY_JSON]

Reads the run's progress.csv (one row per evaluation: the steps, when training reached them
and when their validation was known, in seconds since the run's first file, and the
per-workpiece validation mean |F - F_target|) and prints, per band, the environment steps and
the seconds at which every workpiece was first known to meet it. With `--command`
(the JSON that bench/quality_bar.py writes when it launches train.py) the seconds count from
the command, as a user waits for them; otherwise from the run's config.json.

Where the time went:
  * before_training_s: from the command to brax handing over the untrained policy (imports,
    building the cells, brax's set-up);
  * compile_training_s: the first training epoch's time beyond a steady epoch's (compiling
    the training program, with a warm cache loading it; the first evaluation's rollout
    compiles beside it);
  * environment_s and learner_s: the steady epochs split by the raw batched environment's
    rate (`--throughput`, bench/throughput.py's best MJX figure): the environment's share is
    steps / raw rate, the rest (policy inference, SGD, evaluations, checkpoints) the learner's;
  * after_training_s: from the last evaluation's result to the command's end (export, summary
    evaluation of every controller, figures).

The epochs are timed by when training reached each step ("reached_s"; runs of older
versions have only "elapsed_s", which is then used for both).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import sys

import common  # bench/common.py: where results go, and their metadata

ABOUT = common.About("Time to quality", "when a run's validation first met each band, and where "
                     "its time went (quality_bar.py writes it beside its result)",
                     command="python bench/time_to_quality.py RUN", minutes=0)


def first_met(rows, cols, band):
    return next((r for r in rows if all(float(r[c]) <= band for c in cols)), None)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("run_dir")
    parser.add_argument("--bands", type=float, nargs="+", default=[0.3, 0.2])
    parser.add_argument("--command", default=None,
                        help="bench/quality_bar.py's JSON for this run (command start and wall)")
    parser.add_argument("--throughput", default=common.latest("throughput") or "",
                        help="bench/throughput.py's result (default: its newest current one)")
    parser.add_argument("--out", default=None, help="also write the result as JSON here")
    args = parser.parse_args(argv)
    with open(os.path.join(args.run_dir, "progress.csv")) as f:
        rows = list(csv.DictReader(f))
    cols = [c for c in rows[0] if c.startswith("eval_") and c.endswith("_mean_abs_force_error_n")
            and c != "eval_mean_abs_force_error_n"]
    # progress.csv's clock starts when the run's first file (config.json) is written
    offset_s, command_wall_s = 0.0, None
    if args.command:
        with open(args.command) as f:
            cmd = json.load(f)
        start = cmd.get("command_start_unix")
        if start:
            offset_s = os.path.getmtime(os.path.join(args.run_dir, "config.json")) - start
        command_wall_s = cmd.get("command_wall_s")

    def t(row):  # when the row's validation was known
        return float(row["elapsed_s"]) + offset_s

    def reached(row):  # when training reached the row's step
        return float(row.get("reached_s") or row["elapsed_s"]) + offset_s

    bands = {}
    for band in args.bands:
        hit = first_met(rows, cols, band)
        bands[f"{band:g}"] = {"steps": int(hit["step"]) if hit else None,
                              "seconds": round(t(hit), 1) if hit else None}
    steps = [float(r["step"]) for r in rows]
    reached_s = [reached(r) for r in rows]
    epochs = [(steps[i + 1] - steps[i], reached_s[i + 1] - reached_s[i])
              for i in range(len(rows) - 1)]
    names = [c[len("eval_"):-len("_mean_abs_force_error_n")] for c in cols]
    result = {"run_dir": args.run_dir, "workpieces": names,
              "time_counts_from": "the command" if args.command else "config.json",
              "bands_n": bands, "command_wall_s": command_wall_s,
              "before_training_s": round(reached(rows[0]), 1)}
    if len(epochs) >= 2:
        steady = [dt / ds for ds, dt in epochs[1:]]  # seconds per step, after the first epoch
        per_step = sum(steady) / len(steady)
        result["compile_training_s"] = round(epochs[0][1] - epochs[0][0] * per_step, 1)
        result["steady_training_steps_per_s"] = round(1 / per_step, 1)
        steady_steps = sum(ds for ds, _ in epochs[1:])
        steady_s = sum(dt for _, dt in epochs[1:]) + epochs[0][0] * per_step
        if os.path.exists(args.throughput):
            with open(args.throughput) as f:
                tp = json.load(f)
            raw = max(r["mjx"]["control_steps_per_s"] for r in tp["rows"])
            env_s = (steady_steps + epochs[0][0]) / raw
            result.update(raw_env_control_steps_per_s=round(raw, 1),
                          environment_s=round(env_s, 1), learner_s=round(steady_s - env_s, 1))
    if command_wall_s is not None:
        result["after_training_s"] = round(command_wall_s - t(rows[-1]), 1)
    print(json.dumps(result, indent=2))
    if args.out:
        with open(args.out, "w") as f:
            json.dump(result, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
