"""The quality bar, checked: run the default training (or read finished runs) and exit 1 if
the bar, or with --twin the margin, is missed on any seed.

    python bench/quality_bar.py                       # python train.py into runs/quality-bar-<time>
    python bench/quality_bar.py --seeds 0 1 2 --twin  # three seeds, each also judged in the twin
    python bench/quality_bar.py --run runs/<run>      # check finished runs' summary.json
    python bench/quality_bar.py -- --ppo.num_timesteps 409600   # train.py arguments after --

The bar, per part, on each run's held-out summary episodes in MJX: PPO's mean |F - F_target|
after settling within ppo.band_n and no control at least 5x worse. The margin (--twin), per
run, in the twin on evaluate.py's first two episode sets: TWIN_MARGIN_N, planar at most the
tuned PI's error, no control at least 5x worse. Runs go one after another; the first is cold
if the compilation cache is empty. Beside quality_bar.json, time_to_quality.json holds the
first run's split of its time (`time_split`). Exit 0: met on every run; 1: missed; 2: a run
failed or has no summary.
"""

import csv
import json
import os
import subprocess
import sys
import time
from typing import List, Optional

import common
from page import read, n3, duration, table, each

ROOT = common.ROOT

ABOUT = common.About("The default run: time to the quality bar", "the default run's quality bar "
                     "(and with --twin its margin), cold, on one or more seeds",
                     command="python bench/quality_bar.py", minutes=7)


TWIN_MARGIN_N = {"curved": 0.16, "planar": 0.07}
"""The default's margin in the twin: its largest mean |F - F_target| per workpiece (N)."""
TWIN_SETS = (0, 1)
"""evaluate.py's episode sets (--seed) the margin is judged on."""
NONE_FACTOR = 5.0
"""No control must be at least this much worse than the policy."""


def main(argv=None) -> int:
    parser = common.parser(__doc__, "quality_bar", "quality_bar.json")
    parser.add_argument("--run", nargs="+", default=None, help="finished run directories to check")
    parser.add_argument("--seeds", type=int, nargs="+", default=None,
                        help="train one run per seed (--ppo.seed), one after another")
    parser.add_argument("--twin", action="store_true",
                        help="also judge each run in the twin (evaluate.py --no-mjx on 2 sets)")
    parser.add_argument("train_args", nargs="*", help="arguments for train.py (after --)")
    args = parser.parse_args(argv)
    folder = os.path.dirname(os.path.abspath(args.out))
    os.makedirs(folder, exist_ok=True)
    runs = []
    seeds = [] if args.run else (args.seeds or [None])
    for seed in seeds:
        stamp = time.strftime("quality-bar-%Y%m%d-%H%M%S")
        run_dir = os.path.join(ROOT, "runs", stamp if seed is None else f"{stamp}-seed{seed}")
        seed_args = [] if seed is None else ["--ppo.seed", str(seed)]
        t0 = time.time()
        done = subprocess.run([sys.executable, os.path.join(ROOT, "train.py"), "--run-dir",
                               run_dir, *args.train_args, *seed_args], cwd=ROOT)
        wall_s = time.time() - t0
        if done.returncode != 0:
            print(f"train.py failed (exit {done.returncode})", file=sys.stderr)
            return 2
        runs.append({"run_dir": run_dir, "seed": seed, "command_wall_s": wall_s,
                     "command_start_unix": t0})
    for run_dir in args.run or []:
        runs.append({"run_dir": run_dir, "seed": None, "command_wall_s": None,
                     "command_start_unix": None})
    # the first run's split of the time (the cold one, if the cache was empty)
    if runs and os.path.isfile(os.path.join(runs[0]["run_dir"], "progress.csv")):
        common.write_json(os.path.join(folder, "time_to_quality.json"), time_split(
            runs[0]["run_dir"], runs[0]["command_start_unix"], runs[0]["command_wall_s"]))
    for run in runs:
        try:
            with open(os.path.join(run["run_dir"], "summary.json")) as f:
                summary = json.load(f)
        except (OSError, json.JSONDecodeError) as exc:
            print(f"{run['run_dir']}: no readable summary.json ({exc})", file=sys.stderr)
            return 2
        run.update(train_wall_s=summary.get("train_wall_s"),
                   trained_env_steps=summary.get("trained_env_steps"),
                   quality_bar=summary["quality_bar"],
                   met=all(b["met"] for b in summary["quality_bar"].values()))
        print(f"{os.path.relpath(run['run_dir'], ROOT)}:")
        for wp, b in run["quality_bar"].items():
            print(f"  {wp:>8} (MJX summary): ppo {b['ppo_mean_abs_err_n']:.3f} N (limit "
                  f"{b['limit_n']} N), no control {b['none_over_ppo']:.0f}x worse: "
                  f"{'met' if b['met'] else 'MISSED'}")
        if args.twin:
            run["twin"] = twin_margin(run["run_dir"])
            run["met"] = run["met"] and all(m["met"] for m in run["twin"].values())
        run["run_dir"] = os.path.relpath(run["run_dir"], ROOT)
    met = all(r["met"] for r in runs)
    verdict = {"met": met, "date": time.strftime("%Y-%m-%d"), "train_args": args.train_args,
               "runs": runs, "worst": worst(runs)}
    common.save(args.out, verdict)
    print(f"worst of {len(runs)} run(s): " + ", ".join(
        f"{k} {v:.3f} N" for k, v in verdict["worst"].items()))
    print(f"quality bar{' and twin margin' if args.twin else ''} {'met' if met else 'MISSED'}")
    return 0 if met else 1


def time_split(run_dir: str, start_unix: Optional[float] = None,
               wall_s: Optional[float] = None, bands=(0.3, 0.2)) -> dict:
    """When a run's validation first met each band on every part, and where its time went, from
    its progress.csv (seconds from the command when its start is given, else from the run's
    first file, config.json):
    - before_training_s: to brax handing over the untrained policy;
    - compile_training_s: the first epoch's time beyond a steady epoch's;
    - environment_s and learner_s: the steady epochs split by bench/throughput.py's newest
      raw MJX rate (the environment's share is steps / that rate);
    - after_training_s: from the last evaluation to the command's end."""
    with open(os.path.join(run_dir, "progress.csv")) as f:
        rows = list(csv.DictReader(f))
    cols = [c for c in rows[0] if c.startswith("eval_") and c.endswith("_mean_abs_force_error_n")
            and c != "eval_mean_abs_force_error_n"]
    offset_s = os.path.getmtime(os.path.join(run_dir, "config.json")) - start_unix \
        if start_unix else 0.0
    known = lambda row: float(row["elapsed_s"]) + offset_s  # noqa: E731 - its validation known
    reached = lambda row: float(row.get("reached_s") or row["elapsed_s"]) + offset_s  # noqa: E731
    out = {"run_dir": run_dir, "workpieces": [c[5:-len("_mean_abs_force_error_n")] for c in cols],
           "time_counts_from": "the command" if start_unix else "config.json", "bands_n": {},
           "command_wall_s": wall_s, "before_training_s": round(reached(rows[0]), 1)}
    for band in bands:
        hit = next((r for r in rows if all(float(r[c]) <= band for c in cols)), None)
        out["bands_n"][f"{band:g}"] = {"steps": int(hit["step"]) if hit else None,
                                       "seconds": round(known(hit), 1) if hit else None}
    epochs = [(float(b["step"]) - float(a["step"]), reached(b) - reached(a))
              for a, b in zip(rows, rows[1:])]
    if len(epochs) >= 2:
        per_step = sum(dt / ds for ds, dt in epochs[1:]) / (len(epochs) - 1)  # steady epochs
        out["compile_training_s"] = round(epochs[0][1] - epochs[0][0] * per_step, 1)
        out["steady_training_steps_per_s"] = round(1 / per_step, 1)
        steady_s = sum(dt for _, dt in epochs[1:]) + epochs[0][0] * per_step
        throughput = common.latest("throughput")
        if throughput:
            raw = max(r["mjx"]["control_steps_per_s"] for r in common.read_json(throughput)["rows"])
            env_s = sum(ds for ds, _ in epochs) / raw
            out.update(raw_env_control_steps_per_s=round(raw, 1), environment_s=round(env_s, 1),
                       learner_s=round(steady_s - env_s, 1))
    if wall_s is not None:
        out["after_training_s"] = round(wall_s - known(rows[-1]), 1)
    return out


def twin_margin(run_dir: str) -> dict:
    """The margin of one run in the twin, per episode set and workpiece."""
    out = {}
    for seed in TWIN_SETS:
        eval_dir = os.path.join(run_dir, f"eval-twin-seed{seed}")
        done = subprocess.run([sys.executable, os.path.join(ROOT, "evaluate.py"), "--policy",
                               os.path.join(run_dir, "policy.npz"), "--no-mjx", "--seed",
                               str(seed), "--out", eval_dir], cwd=ROOT, capture_output=True,
                              text=True)
        if done.returncode != 0:
            raise SystemExit(f"evaluate.py failed on {run_dir}:\n{done.stdout}{done.stderr}")
        with open(os.path.join(eval_dir, "report.json")) as f:
            scenarios = json.load(f)["scenarios"]
        for wp, limit in TWIN_MARGIN_N.items():
            if wp not in scenarios:
                continue
            err = {c: scenarios[wp][c]["mean_abs_err_n"] for c in ("none", "pi", "ppo")}
            ok = (err["ppo"] <= limit and err["none"] >= NONE_FACTOR * err["ppo"]
                  and (wp != "planar" or err["ppo"] <= err["pi"]))
            out[f"{wp}_set{seed}"] = {"ppo_n": err["ppo"], "pi_n": err["pi"],
                                      "none_n": err["none"], "limit_n": limit, "met": ok}
            print(f"  {wp:>8} (twin, set {seed}): ppo {err['ppo']:.3f} N, PI {err['pi']:.3f} N "
                  f"(limit {limit} N{', and the PI' if wp == 'planar' else ''}): "
                  f"{'met' if ok else 'MISSED'}")
    return out


def worst(runs) -> dict:
    """The largest PPO error over the runs: per workpiece in the MJX summary, and in the twin
    over both sets (N)."""
    out = {}
    for run in runs:
        for wp, b in run["quality_bar"].items():
            out[f"{wp}_summary"] = max(out.get(f"{wp}_summary", 0.0), b["ppo_mean_abs_err_n"])
        for key, m in run.get("twin", {}).items():
            wp = key.rsplit("_set", 1)[0]
            out[f"{wp}_twin"] = max(out.get(f"{wp}_twin", 0.0), m["ppo_n"])
    return out


def verdict(run: dict) -> str:
    """The quality bar's verdict of one run, and the twin margin's when it was judged."""
    bar = "met" if all(b["met"] for b in run["quality_bar"].values()) else "missed"
    margin = "met" if all(m["met"] for m in run.get("twin", {}).values()) else "missed"
    return f"bar {bar}, margin {margin}" if "twin" in run else bar


def band_time(ttq, band: str) -> str:
    """When validation first met `band` on both parts, from a time_to_quality.json (or "-")."""
    seconds = ttq["bands_n"][band]["seconds"] if ttq else None
    return duration(seconds) if seconds is not None else "-"


def render(results: List[dict]) -> List[str]:
    rows = []
    for r in results:
        bar = read(r, "quality_bar.json")
        ttq = read(r, "time_to_quality.json") if "time_to_quality.json" in r["files"] else None
        for i, run in enumerate(bar["runs"]):
            summary, twin = run["quality_bar"], run.get("twin", {})
            seed = "" if run.get("seed") is None else f" seed {run['seed']}"
            worst_twin = worst([run])
            rows.append([r["meta"]["variant"] + seed, r["meta"]["machine"]["cpu"],
                         duration(run["command_wall_s"]) if run["command_wall_s"] else "-",
                         band_time(ttq, "0.3") if i == 0 else "-",
                         band_time(ttq, "0.2") if i == 0 else "-",
                         " / ".join(n3(summary[w]["ppo_mean_abs_err_n"]) for w in summary),
                         " / ".join(n3(worst_twin[f"{w}_twin"]) if f"{w}_twin" in worst_twin
                                    else "-" for w in summary) if twin else "-",
                         verdict(run)])
    lines = ["The default `python train.py`, from the command to the last file, compiling "
             "included (cold: an empty compilation cache; with several seeds the first run is "
             "cold and the later ones load its programs). Validation is checked once per "
             "epoch (286,720 steps by default), so the times to a band are known to within "
             "one epoch. The twin "
             "column is the worst of evaluate.py's first two episode sets; the margin asks "
             "curved <= 0.16 N and planar <= 0.07 N and <= the tuned PI there. A fixed seed "
             "is bit-identical on one machine; on another CPU the learner's sums round "
             "differently and the summary is another draw of the same training.", ""]
    lines += table(["variant", "CPU", "whole command", "validation <= 0.3 N, both parts",
                    "<= 0.2 N, both parts", "summary PPO planar / curved, N",
                    "twin PPO planar / curved, N", "verdict"], rows) + [""]
    return lines + each(results, lambda r: [])


if __name__ == "__main__":
    sys.exit(main())
