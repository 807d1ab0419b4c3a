"""The depth each checkpoint of a removal run leaves: does the exported checkpoint (the best by
validation reward) hold the depth best? Every complete checkpoint of the run is evaluated on
evaluate.py's sweep episodes, in the twin (the same episodes and sensor noise as
`evaluate.py --sweep-stiffness`, seed 0), on the curved and random parts.

    python bench/experiments/checkpoint_depth.py --run-dir runs/removal [--sweep 1000 2000 4000] [--out DIR]
        [--revalidate]

Each row is one checkpoint: its validation figures (those `ppo.export_metric` picks by: the
reward and, for a run that recorded them, the validation passes' depth CV), and the removal
policy's centre-line depth CV, deepest point over h* and dwell marks at each stiffness.
`--revalidate` runs the run's own validation (MJX) again on every checkpoint, for the depth
figures of a run trained before they were recorded.
"""

from __future__ import annotations

import argparse
import os
import sys
from typing import List

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import common
from page import table, each_result

PARTS = ("curved", "procedural")
KEYS = ("depth_cv", "peak_ratio", "dwell_start_ratio", "dwell_end_ratio")
ABOUT = common.About("The depth along a removal run", "every checkpoint of a removal run on the "
                     "sweep's depth CV, beside its validation figures",
                     command="python bench/experiments/checkpoint_depth.py --run-dir RUN",
                     minutes=20)


def ranks(values):
    """Ranks 0..n-1 of `values` (no ties expected: CVs of different checkpoints)."""
    import numpy as np

    out = np.empty(len(values))
    out[np.argsort(values)] = np.arange(len(values))
    return out


def rank_agreement(checkpoints) -> dict:
    """Per sweep row "<part>/<N/m>": the Spearman rank correlation over the checkpoints between
    the validation passes' depth CV on that part and the sweep's (1: the validation ranks the
    checkpoints as the sweep does), "depth_cv"; the same for the geometric mean over the parts
    that the export ranks by, "overall_depth_cv"; and for the validation reward (negated, so
    that 1 again means the same order), "reward". A figure the checkpoints lack is left out."""
    import numpy as np

    out = {}
    for key in checkpoints[0]["sweep"]:
        part = key.split("/")[0]
        sweep = ranks([c["sweep"][key]["depth_cv"] for c in checkpoints])
        row = {"reward": float(np.corrcoef(ranks([-c["validation"]["reward"]
                                                   for c in checkpoints]), sweep)[0, 1])}
        for name, field in (("depth_cv", f"{part}/depth_cv"), ("overall_depth_cv", "depth_cv")):
            if all(field in c["validation"] for c in checkpoints):
                row[name] = float(np.corrcoef(ranks([c["validation"][field]
                                                     for c in checkpoints]), sweep)[0, 1])
        out[key] = row
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--run-dir", required=True)
    parser.add_argument("--sweep", nargs="+", type=float, default=[1000.0, 2000.0, 4000.0])
    parser.add_argument("--out", default=common.default_dir("checkpoint_depth"))
    parser.add_argument("--revalidate", action="store_true",
                        help="rerun the run's MJX validation on every checkpoint")
    args = parser.parse_args(argv)
    if any(k <= 0 for k in args.sweep):
        parser.error("--sweep takes stiffness values > 0 N/m")
    policy_path = os.path.join(args.run_dir, "policy.npz")
    if not os.path.isfile(policy_path):
        parser.error(f"--run-dir: no policy.npz in {args.run_dir!r} (a finished training run)")
    from grind_mjx import policy_io
    from grind_mjx.control import classical
    from grind_mjx.evaluation import policy_config, twin_eval
    from grind_mjx.training.checkpoints import (DEPTH_CV_METRIC, DEPTH_OFF_TARGET_METRIC,
                                                VALIDATION_METRIC, RunCheckpoints)
    from grind_mjx.training.policy import policy_arrays
    from grind_mjx.training.run_config import RunConfig

    exported = policy_io.load(policy_path)
    env_cfg = policy_config.env_config_for(exported)
    run_cfg = RunConfig(env=env_cfg, ppo=policy_config.trained_ppo_config(exported))
    cells = policy_config.evaluated_cells(exported, env_cfg, PARTS)
    scoring = policy_config.Scoring.of(exported)
    ckpts = RunCheckpoints(args.run_dir, create=False)
    evaluator = None
    if args.revalidate:
        from grind_mjx.training.evaluator import Evaluator
        from grind_mjx.training.run import build_env

        evaluator = Evaluator(build_env(run_cfg), run_cfg)
    result = {"run_dir": args.run_dir, "exported_step": int(exported.meta["trained_env_steps"]),
              "sweep_n_per_m": args.sweep, "checkpoints": []}
    for step in ckpts.steps():
        if step == 0:
            continue  # the untrained networks
        params = ckpts.load(step)
        policy = policy_io.NumpyPolicy(*policy_arrays(run_cfg, params), exported.meta)
        rows = twin_eval.twin_sweep(cells, args.sweep, policy, classical.PIGains(),
                                    twin_eval.SWEEP_EPISODES, 0, scoring)
        saved = ckpts.metrics(step)
        validation = {"reward": saved[VALIDATION_METRIC]}
        if DEPTH_CV_METRIC in saved:
            validation.update(depth_cv=saved[DEPTH_CV_METRIC],
                              depth_off_target=saved[DEPTH_OFF_TARGET_METRIC])
            validation.update({f"{w}/depth_cv": saved[f"eval_{w}_depth_cv"]
                               for w in run_cfg.ppo.workpieces if f"eval_{w}_depth_cv" in saved})
        if evaluator is not None:
            again = evaluator.validation(params[:2])
            validation.update({k: v for k, v in again.items()
                               if k.startswith("depth") or k.endswith("/depth_cv")})
        entry = {"step": step, "validation": validation,
                 "sweep": {f"{r['workpiece']}/{r['stiffness_n_per_m']:g}":
                           {k: r["ppo"]["removal"][k] for k in KEYS} for r in rows}}
        result["checkpoints"].append(entry)
        print(step, {k: round(v, 4) for k, v in validation.items()},
              {k: round(v["depth_cv"], 4) for k, v in entry["sweep"].items()}, flush=True)
    ckpts.close()
    result["rank_agreement"] = rank_agreement(result["checkpoints"])
    common.save_result(args.out, result)
    print(f"wrote {args.out}/result.json")
    return 0


def render(results: List[dict]) -> List[str]:
    def one(r, data):
        keys = list(data["checkpoints"][0]["sweep"])
        depth = all("depth_cv" in c["validation"] for c in data["checkpoints"])
        rows = [[f"{c['step']:,d}" + (" (exported)" if c["step"] == data["exported_step"]
                                      else ""),
                 f"{c['validation']['reward']:.2f}"]
                # two significant figures: the curved part's CVs are a few thousandths
                + ([f"{c['validation']['depth_cv']:#.2g}"] if depth else [])
                + [f"{c['sweep'][k]['depth_cv']:#.2g}" for k in keys] for c in data["checkpoints"]]
        names = {"depth_cv": "the part's own validation depth CV",
                 "overall_depth_cv": "the geometric mean over the parts",
                 "reward": "the validation reward"}
        agreement = [f"{k} N/m: " + ", ".join(f"{names[n]} {a[n]:.2f}" for n in names if n in a)
                     for k, a in data.get("rank_agreement", {}).items()]
        return [f"`{data['run_dir']}`:", ""] + table(
            ["checkpoint step", "validation reward"] + (["validation depth CV"] if depth else [])
            + [f"CV {k} N/m" for k in keys], rows) + (
            ["", "How the validation figures rank the checkpoints against the sweep's CV "
             "(Spearman, 1 the same order): " + "; ".join(agreement) + "."] if agreement else [])

    return ["Every checkpoint of a removal run on evaluate.py's sweep episodes (twin), beside "
            "its validation figures: the reward and, where recorded, the validation passes' "
            "depth CV (the geometric mean over the parts), the two figures "
            "`--ppo.export_metric` can pick the exported checkpoint by "
            "(`bench/experiments/checkpoint_depth.py`):", ""] + each_result(results, one)


if __name__ == "__main__":
    sys.exit(main())
