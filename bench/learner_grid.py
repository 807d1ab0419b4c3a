"""The learner's shape for a CPU: time to quality of `python train.py` for a grid of PPO settings.

    python bench/learner_grid.py                     # every point, one after the other
    python bench/learner_grid.py --only base small_mb # some points
    python bench/learner_grid.py --list              # the points and their flags

Each point is the default run with some `--ppo.*` / `--env.*` flags on top (the defaults of
the day: the points before "history4" ran on the paper observation, the later ones on the
history default; each row records its date). It runs through
bench/quality_bar.py (train.py from the command to the last file, the held-out summary's bar)
and bench/time_to_quality.py (steps and seconds to 0.3 N and 0.2 N on both parts' validation,
the compile / steady split), and appends one row to bench/results/learner_grid.json.

Points run one after the other on a shared machine: compare the steps to a band (exact for a
seed) first and the seconds second. The compilation cache is left as the user has it, so a
point whose program shapes were compiled before loads them.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)

import quality_bar  # noqa: E402
import time_to_quality  # noqa: E402
import record  # noqa: E402  (bench/record.py: where results go, and their metadata)

POINTS = {
    "base": [],
    # one gradient step per 40 samples instead of 160 (minibatches of 16 x 20 samples)
    "small_mb": ["--ppo.batch_size", "16", "--ppo.num_minibatches", "128",
                 "--ppo.num_updates_per_batch", "4"],
    # brax's own step-size schedule: larger steps while the policy changes little
    "adaptive_kl": ["--ppo.learning_rate_schedule", "adaptive_kl"],
    # half the samples per update, the same passes
    "half_batch": ["--ppo.num_minibatches", "16"],
    # a smaller critic: the learner is the larger half of the steady time
    "small_critic": ["--ppo.value_hidden_sizes", "128", "128"],
    # a quarter of the environments: an update every 10,240 samples instead of 40,960
    "small_envs": ["--ppo.num_envs", "64", "--ppo.batch_size", "32", "--ppo.num_minibatches",
                   "16"],
    # twice the curved part's share of the training episodes: it is the harder one
    "curved_weight": ["--ppo.part_weights", "1", "2"],
    # the last 4 wrenches and actions as the observation (28 numbers): the force's trend
    "history4": ["--env.observation_mode", "history", "--env.history_length", "4"],
    # the same, on a second seed: is its lead over the 256-env default more than one seed's luck?
    "small_envs_seed1": ["--ppo.num_envs", "64", "--ppo.batch_size", "32",
                         "--ppo.num_minibatches", "16", "--ppo.seed", "1"],
    # (over the history default) a longer history
    "history8": ["--env.history_length", "8"],
    # (2026-12-16, over the 307,200-step default of 64 envs, which then had an entropy bonus
    # of 1e-3; each flag list names it, so the points still mean that after the change)
    "lr_5e-4": ["--ppo.entropy_cost", "1e-3", "--ppo.learning_rate", "5e-4"],
    "lr_1e-3": ["--ppo.entropy_cost", "1e-3", "--ppo.learning_rate", "1e-3"],
    "minibatch_32": ["--ppo.entropy_cost", "1e-3", "--ppo.batch_size", "16",
                     "--ppo.num_minibatches", "32"],
    # no entropy bonus: the default since 2026-12-16
    "entropy_0": ["--ppo.entropy_cost", "0"],
    "entropy_0_seed1": ["--ppo.entropy_cost", "0", "--ppo.seed", "1"],
    "entropy_0_lr_5e-4": ["--ppo.entropy_cost", "0", "--ppo.learning_rate", "5e-4"],
}
"""Grid points: extra train.py flags over the defaults. The points in bench/results ran over
the defaults of their commit (before 0.6: 4 periods of history, no path preview, 307,200
steps); a point run today runs over today's."""


def run_point(name: str, flags, results_dir: str) -> dict:
    """Runs one point; returns its row (verdict, bands, split)."""
    bar_json = os.path.join(results_dir, f"grid_{name}_bar.json")
    ttq_json = os.path.join(results_dir, f"grid_{name}_ttq.json")
    code = quality_bar.main(["--out", bar_json, "--", *flags])
    if code == 2:
        return {"point": name, "flags": flags, "error": "train.py failed"}
    with open(bar_json) as f:
        bar = json.load(f)
    run_dir = os.path.join(ROOT, bar["run_dir"])
    time_to_quality.main([run_dir, "--command", bar_json, "--out", ttq_json])
    with open(ttq_json) as f:
        ttq = json.load(f)
    return {"point": name, "flags": flags, "date": time.strftime("%Y-%m-%d %H:%M"),
            "met": bar["met"], "command_wall_s": round(bar["command_wall_s"], 1),
            "summary_ppo_mean_abs_err_n": {w: round(b["ppo_mean_abs_err_n"], 3)
                                           for w, b in bar["quality_bar"].items()},
            **{k: ttq.get(k) for k in ("bands_n", "before_training_s", "compile_training_s",
                                       "steady_training_steps_per_s")}}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", nargs="+", choices=sorted(POINTS), default=None)
    parser.add_argument("--list", action="store_true", help="print the points and exit")
    parser.add_argument("--out", help="the result file (default: a new folder under bench/results/learner_grid/)",
                        default=os.path.join(record.default_dir("learner_grid"), "result.json"))
    args = parser.parse_args(argv)
    if args.list:
        for name, flags in POINTS.items():
            print(f"{name}: {' '.join(flags) or '(the defaults)'}")
        return 0
    results_dir = os.path.dirname(args.out)
    os.makedirs(results_dir, exist_ok=True)
    rows = []
    if os.path.exists(args.out):
        with open(args.out) as f:
            rows = json.load(f)["rows"]
    for name in args.only or list(POINTS):
        rows.append(run_point(name, POINTS[name], results_dir))
        record.save(args.out, {"machine": os.uname().nodename, "rows": rows})
        print(json.dumps(rows[-1]), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
