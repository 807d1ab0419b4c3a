"""Where the dwell marks come from: the PI at a constant force target against the PI whose
target follows the feed, on the removal preset's cell (removal on, a feed that ramps from rest
and back to it), in the twin.

    python bench/experiments/feed_scheduled_force.py [--episodes 32] [--offset-range-m M] [--floor F] [--out DIR]

The Hertz depth of a pass is h0 = 3 k_p v_c F / (4 a v_f) with a ~ F^(1/3) (docs/removal.md),
so the force that leaves the target's depth at feed v is

    F*(v) = F_target (v v_c(v_feed) / (v_feed v_c(v)))^(3/2),

floored at `--floor` x F_target so that the head stays in contact. The scheduled PI tracks
F*(v) of the period it drives; the plain PI tracks F_target. Both have the tuned gains
(`classical.PIGains()`). `--offset-range-m 0` starts every episode on the taught contact
(no randomised start), which separates the start's approach from its dwell at rest.
"""

from __future__ import annotations

import argparse
from typing import Dict, List
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import common  # noqa: E402  (bench/common.py)
from common import read, n3, table, each  # noqa: E402

TITLE = "Where the dwell marks come from"
DESCRIPTION = "the PI at a constant target against the PI whose target follows the feed"
COMMAND = "python bench/experiments/feed_scheduled_force.py"
MINUTES = 5

CELL = {"removal.enabled": True, "feed_acceleration_m_per_s2": 0.1}
"""The removal preset's physics (grind_mjx/training/presets.py), without its observation."""
PARTS = ("planar", "curved", "procedural")


def controllers(cell, floor: float):
    """{"pi", "feed_pi"}: BatchTwin controllers act(obs (E, obs), memory (E, 2)) with memory
    (previous force error N, the period index of the last action)."""
    from grind_mjx.control import classical, depth_schedule, geometry

    cfg, head = cell.cfg, cell.consts.head_radius_m
    gains = classical.PIGains()

    def tracking(target_scale):
        def act(obs, memory):
            period = memory[:, 1] + 1.0  # the action drives the period after this one
            error = (classical.normal_force_from_obs(obs, cfg)
                     - cfg.target_force_n * target_scale(period + 1.0))
            action = -(gains.kp * (error - memory[:, 0]) + gains.ki * error)
            return np.clip(action, -1.0, 1.0)[:, None], np.stack([error, period], axis=1)
        return act

    def feed_scale(periods):
        v = geometry.feed_speed_m_per_s(periods, cfg, np)
        return np.maximum(depth_schedule.feed_factor(v, cfg, head, np), floor)

    return {"pi": tracking(lambda periods: 1.0), "feed_pi": tracking(feed_scale)}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=32)
    parser.add_argument("--offset-range-m", type=float, default=None,
                        help="initial_offset_range_m (default: the config's, 0.01 m)")
    parser.add_argument("--floor", type=float, default=0.2)
    parser.add_argument("--out", default=common.default_dir("feed_scheduled_force"))
    args = parser.parse_args(argv)
    from grind_mjx.control import streams
    from grind_mjx.evaluation.removal_metrics import removal_metrics
    from grind_mjx.twin.batch_twin import BatchTwin
    from grind_mjx.twin.cell import Cell

    overrides = dict(CELL)
    if args.offset_range_m is not None:
        overrides["initial_offset_range_m"] = args.offset_range_m
    result = {"cell": overrides, "floor": args.floor, "episodes": args.episodes, "parts": {}}
    for wp in PARTS:
        cell = Cell.build(wp, **overrides)
        params = streams.episode_set(cell, args.episodes, "evaluation", 0)
        result["parts"][wp] = {}
        for name, act in controllers(cell, args.floor).items():
            traces = BatchTwin(cell, args.episodes).run(act, params,
                                                        np.zeros((len(params), 2)))
            row = removal_metrics(cell, params, traces)
            row["mean_abs_force_error_n"] = float(np.nanmean(np.abs(traces["force_error_n"])))
            result["parts"][wp][name] = row
            print(wp, name, {k: round(row[k], 3) for k in (
                "depth_cv", "gouge_ratio", "dwell_start_ratio", "dwell_end_ratio")}, flush=True)
    common.save(os.path.join(args.out, "result.json"), result)
    print(f"wrote {args.out}/result.json")
    return 0



# ---------------------------------------------------------------------------------------------
# THE RESULTS PAGE


def render(results: List[dict]) -> List[str]:
    def one(r):
        data = read(r, "result.json")
        offset = data["cell"].get("initial_offset_range_m")
        start = ("every episode starting on the taught contact" if offset == 0.0
                 else "the randomised start")
        rows = [[wp, c, n3(m["mean_abs_force_error_n"]), n3(m["depth_cv"]),
                 f"{m['gouge_ratio']:.2f}", f"{m['dwell_start_ratio']:.2f}",
                 f"{m['dwell_end_ratio']:.2f}"]
                for wp, by in data["parts"].items() for c, m in by.items()]
        return ([f"{data['episodes']} episodes per part, {start}, the floor "
                 f"{data['floor']:g} x F_target:", ""]
                + table(["part", "controller", "mean abs F err N", "CV", "max / h*",
                         "dwell start", "dwell end"], rows))

    return ["The PI at a constant target (pi) against the PI whose target follows the feed so "
            "that the Hertz depth stays the target's (feed_pi), on the removal preset's cell "
            "(`bench/experiments/feed_scheduled_force.py`'s docstring has the schedule):", ""] + each(
                results, one)


if __name__ == "__main__":
    sys.exit(main())
