"""Where a removal policy's centre-line depth CV comes from: on evaluate.py's sweep episodes
(twin, seed 0), the depth along the pass and the CV over windows that start later than the
steady window does. The sensor noise is evaluate.py's where `--sweep` is evaluate.py's
(`--sweep 1000 2000 4000`, its default sweep): the noise is drawn over all points' episodes
together, so another set of points meets other draws on the same episodes.

    python bench/experiments/depth_profile.py --policy RUN/policy.npz [--sweep 2000] [--later-mm 0 1 2 4]
        [--out bench/results/depth_profile/<date>/]

Per part and stiffness, for the policy and the stiffness-scheduled PI at the target force:
- the CV of the steady window (`removal_metrics.zones_m` from each end: evaluate.py's CV) and
  of that window less its first 1, 2, 4 mm (`--later-mm`), the mean over the episodes;
- the arc where each episode's head first presses with 10 % of the target force (its
  landing), and the Spearman correlation over the episodes between landing and CV;
- the split of the CV between the force for the depth F* and its tracking: the CV of the
  depth over (F / F*)^(2/3) (the depth F* held exactly would leave, since h ~ F^(2/3) at a
  point; F averaged over the periods the patch takes to pass), and the CV of (F / F*)^(2/3);
- the mean, lowest and highest depth over h* across the episodes, every 0.5 mm of the pass.
"""

from __future__ import annotations

import argparse
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [os.path.dirname(HERE), HERE]  # bench/ (common, page) and its sibling

from checkpoint_depth import PARTS, ranks  # the same parts as the checkpoints' study
import common
from page import table, each_result, FAMILY

ABOUT = common.About("Where the depth's CV comes from", "where a removal policy's centre-line "
                     "depth CV comes from: landing, windows, tracking",
                     command="python bench/experiments/depth_profile.py --policy RUN/policy.npz",
                     minutes=10)

CONTROLLERS = ("scheduled_pi", "ppo")
PROFILE_STEP_M = 0.0005
"""The profile's spacing along the pass (m)."""


def window_cv(arcs, depth, lo_m: float, hi_m: float) -> float:
    """The CV of `depth` (N,) over the arcs (N,) (m) in [lo_m, hi_m]."""
    import numpy as np

    inside = (arcs >= lo_m) & (arcs <= hi_m)
    return float(np.std(depth[inside]) / np.mean(depth[inside]))


def spearman(a, b) -> float:
    """The rank correlation of two equal-length sequences (ties in the order given)."""
    import numpy as np

    return float(np.corrcoef(ranks(a), ranks(b))[0, 1])


def part_figures(cell, params, traces, later_m):
    """One controller's figures on one part's episodes (module docstring)."""
    import numpy as np

    from grind_mjx.control import geometry
    from grind_mjx.evaluation import removal_metrics
    from grind_mjx.task.config import APPROACH_CONTACT_FRACTION

    rows, profiles, landing, split = [], [], [], []
    for i, p in enumerate(params):
        arcs, depth = removal_metrics.centre_line(
            cell, p, traces["removal_depth_m"][i], traces["removal_origin_xy_m"][i],
            float(traces["removal_cell_m"][i]))
        zone = removal_metrics.zones_m(cell, p)
        end = arcs[-1] - zone
        rows.append([window_cv(arcs, depth, zone + d, end) for d in later_m])
        tracked = removal_metrics.tracked_fraction(cell, p, traces["normal_force_n"][i], arcs)
        split.append([window_cv(arcs, depth / tracked, zone, end),
                      window_cv(arcs, tracked, zone, end)])
        samples = np.arange(0.0, arcs[-1], PROFILE_STEP_M)
        profiles.append(np.interp(samples, arcs, depth) / removal_metrics.target_depth_m(cell, p))
        force = traces["normal_force_n"][i]
        # where the guarded approach would hand over (`approach_speed_m_per_s`)
        landed = int(np.argmax(force >= APPROACH_CONTACT_FRACTION * float(p.target_force_n)))
        landing.append(float(geometry.path_arc_m(0.0, landed + 1.0, cell.cfg, np)))
    rows, profiles, split = np.array(rows), np.array(profiles), np.array(split).mean(axis=0)
    return {"cv_from_later_start": {f"{d * 1e3:g}": float(v)
                                    for d, v in zip(later_m, rows.mean(axis=0))},
            "cv_if_force_for_depth_held": float(split[0]),
            "cv_of_force_over_force_for_depth": float(split[1]),
            "zone_mm": float(zone * 1e3),
            "landing_arc_mm": {"mean": float(np.mean(landing)) * 1e3,
                               "min": float(np.min(landing)) * 1e3,
                               "max": float(np.max(landing)) * 1e3},
            "landing_cv_spearman": spearman(landing, rows[:, 0]),
            "profile": {"arc_mm": (samples * 1e3).round(2).tolist(),
                        "mean_over_target": profiles.mean(axis=0).round(4).tolist(),
                        "min_over_target": profiles.min(axis=0).round(4).tolist(),
                        "max_over_target": profiles.max(axis=0).round(4).tolist()}}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--policy", required=True, help="a removal run's policy.npz")
    parser.add_argument("--sweep", nargs="+", type=float, default=[2000.0])
    parser.add_argument("--later-mm", nargs="+", type=float, default=[0.0, 1.0, 2.0, 4.0])
    parser.add_argument("--out", default=common.default_dir("depth_profile"))
    args = parser.parse_args(argv)
    if any(k <= 0 for k in args.sweep) or any(d < 0 for d in args.later_mm):
        parser.error("--sweep takes stiffness values > 0 N/m, --later-mm values >= 0")
    if not os.path.isfile(args.policy):
        parser.error(f"--policy: no file {args.policy!r}")
    import numpy as np

    from grind_mjx import policy_io
    from grind_mjx.control import classical
    from grind_mjx.evaluation import baselines, policy_config, twin_eval

    policy = policy_io.load(args.policy)
    env_cfg = policy_config.env_config_for(policy)
    if not env_cfg.removal.enabled:
        parser.error("--policy: a policy trained with removal on (train.py --preset removal)")
    cells = policy_config.evaluated_cells(policy, env_cfg, PARTS)
    later_m = [d * 1e-3 for d in args.later_mm]
    result = {"policy": args.policy, "sweep_n_per_m": args.sweep,
              "episodes_per_point": twin_eval.SWEEP_EPISODES, "parts": {}}
    for wp, cell in cells.items():
        table = classical.controller_table(cell.cfg, classical.PIGains(), policy, np)
        # every point's episodes in one call, as evaluate.py's sweep runs them: the sensor
        # noise is drawn over the whole batch, so the same --sweep meets the same noise
        count = twin_eval.SWEEP_EPISODES
        params = [p for k in args.sweep for p in twin_eval.sweep_episodes(cell, k, 0, count)]
        traces = {c: baselines.run_episode_traces(cell, table[c], params, 0) for c in CONTROLLERS}
        for j, k in enumerate(args.sweep):
            point = slice(j * count, (j + 1) * count)
            row = result["parts"].setdefault(wp, {})[f"{k:g}"] = {}
            for c in CONTROLLERS:
                row[c] = part_figures(cell, params[point],
                                      {key: v[point] for key, v in traces[c].items()}, later_m)
                print(wp, f"{k:g}", c, row[c]["cv_from_later_start"],
                      "landing mm", {n: round(v, 2) for n, v in row[c]["landing_arc_mm"].items()},
                      "landing-CV rank corr", round(row[c]["landing_cv_spearman"], 2),
                      "CV if F* held", round(row[c]["cv_if_force_for_depth_held"], 4),
                      "CV of (F/F*)^(2/3)", round(row[c]["cv_of_force_over_force_for_depth"], 4),
                      flush=True)
    common.save_result(args.out, result)
    print(f"wrote {args.out}/result.json")
    return 0


def render(results: list) -> list:
    def one(r, data):
        later = next(iter(next(iter(data["parts"].values())).values()))
        widths = list(next(iter(later.values()))["cv_from_later_start"])
        split = "cv_if_force_for_depth_held" in next(iter(later.values()))  # recorded since
        rows = [[FAMILY.get(wp, wp), k, c, f"{m['zone_mm']:.2f}"]
                + [f"{m['cv_from_later_start'][w]:.4f}" for w in widths]
                + [f"{m['landing_arc_mm']['mean']:.2f} / {m['landing_arc_mm']['max']:.2f}",
                   f"{m['landing_cv_spearman']:.2f}"]
                + ([f"{m['cv_if_force_for_depth_held']:.4f}",
                    f"{m['cv_of_force_over_force_for_depth']:.4f}"] if split else [])
                for wp, by_k in data["parts"].items() for k, by_c in by_k.items()
                for c, m in by_c.items()]
        return ([f"`{data['policy']}` on {data['episodes_per_point']} sweep episodes per "
                 "stiffness (twin):", ""]
                + table(["part", "N/m", "controller", "start zone mm"]
                        + [f"CV, window {w} mm later" for w in widths]
                        + ["landing mm (mean / latest)", "landing-CV rank corr."]
                        + (["CV if F* held", "CV of (F / F*)^(2/3)"] if split else []), rows))

    intro = ("Where a removal policy's centre-line depth CV comes from "
             "(`bench/experiments/depth_profile.py`): the CV of evaluate.py's steady window and "
             "of that window started later, where each pass's head first pressed with 10 % of "
             "the target force (its landing), and the rank correlation over the episodes "
             "between the landing and the CV; where recorded, the CV the force for the depth F* "
             "would leave held exactly (the depth over (F / F*)^(2/3)) and the CV of "
             "(F / F*)^(2/3), its tracking:")
    return [intro, ""] + each_result(results, one)


if __name__ == "__main__":
    sys.exit(main())
