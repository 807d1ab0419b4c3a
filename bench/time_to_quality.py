"""Time to quality of a training run: when did the validation error first meet the bar?

    python bench/time_to_quality.py runs/<run> [--band 0.2] [--throughput bench/results/throughput.json]

Reads the run's progress.csv (one row per evaluation, per-workpiece validation mean
|F - F_target|) and prints the wall-clock time and environment steps at which every workpiece
first met the band, the training steps/s between the first and the last evaluation (compile of
the training program included) and between the second and the last (steady), and, if
given, the raw environment throughput of the cell benchmark beside it: the ratio is the
overhead of learning (policy inference, SGD, evaluations, checkpoints).
"""

import argparse
import csv
import json
import os
import sys


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("run_dir")
    parser.add_argument("--band", type=float, default=0.2)
    parser.add_argument("--throughput", default="bench/results/throughput.json")
    args = parser.parse_args(argv)
    with open(os.path.join(args.run_dir, "progress.csv")) as f:
        rows = list(csv.DictReader(f))
    cols = [c for c in rows[0] if c.startswith("eval_") and c.endswith("_mean_abs_force_error_n")
            and c != "eval_mean_abs_force_error_n"]
    hit = next((r for r in rows if all(float(r[c]) <= args.band for c in cols)), None)
    first, second, last = rows[0], rows[min(1, len(rows) - 1)], rows[-1]

    def rate(a, b):
        return (float(b["step"]) - float(a["step"])) / max(
            float(b["elapsed_s"]) - float(a["elapsed_s"]), 1e-9)

    train_sps = rate(first, last)  # includes compiling the training program
    steady_sps = rate(second, last) if len(rows) > 2 else train_sps
    result = {"run_dir": args.run_dir, "band_n": args.band, "workpieces": cols,
              "first_met_step": int(hit["step"]) if hit else None,
              "first_met_elapsed_s": float(hit["elapsed_s"]) if hit else None,
              "first_eval_elapsed_s": float(first["elapsed_s"]),
              "training_steps_per_s": train_sps, "steady_training_steps_per_s": steady_sps}
    if os.path.exists(args.throughput):
        with open(args.throughput) as f:
            tp = json.load(f)
        best = max(r["mjx"]["control_steps_per_s"] for r in tp["rows"])
        result.update(raw_env_control_steps_per_s=best,
                      steady_training_over_raw=steady_sps / best)
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
