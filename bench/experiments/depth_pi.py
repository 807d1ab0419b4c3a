"""The PI given the force for the depth: does a classical controller that tracks F* grind to
depth? On the removal preset's cell and evaluate.py's sweep episodes (the same episodes and
sensor noise as `evaluate.py --sweep-stiffness`, seed 0), in the twin.

    python bench/experiments/depth_pi.py [--sweep 1000 2000 4000] [--gain-scales 0.5 1 2 4] [--out DIR]

The controllers:
- "pi": the tuned PI at the constant target (`classical.PIGains()`), as evaluate.py runs it;
- "scheduled_pi": the stiffness-scheduled PI at the constant target;
- "depth_pi_x<s>": the stiffness-scheduled PI tracking F* of the coming period, read from the
  observation's F_depth[0] as the removal policy reads it, with both gains times s.

Compare with the removal policy's rows of `bench/removal_preset.py`'s eval.json, which holds
the same episodes.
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

TITLE = "A PI given the force for the depth"
DESCRIPTION = "the scheduled PI tracking the force for the depth, on the removal preset's cell"
COMMAND = "python bench/experiments/depth_pi.py"
MINUTES = 10

PARTS = ("planar", "curved", "procedural")
KEYS = ("depth_cv", "peak_ratio", "dwell_start_ratio", "dwell_end_ratio", "depth_mean_um")


def depth_pi(cfg, gain_scale: float):
    """The scheduled PI tracking F*: act(obs (E, obs), memory (E, 3)) -> (action (E, 1),
    memory), memory as `classical.initial_memory` (previous error N, kp, ki)."""
    from grind_mjx.control import classical

    column = cfg.observation_layout.index("F_depth[0]/F_target")

    def act(obs, memory):
        error = (classical.normal_force_from_obs(obs, cfg)
                 - obs[..., column] * cfg.target_force_n)
        return classical.pi_law(error, memory, gain_scale * memory[..., 1],
                                gain_scale * memory[..., 2], np)
    return act


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sweep", nargs="+", type=float, default=[1000.0, 2000.0, 4000.0])
    parser.add_argument("--gain-scales", nargs="+", type=float, default=[0.5, 1.0, 2.0, 4.0])
    parser.add_argument("--episodes", type=int, default=None,
                        help="episodes per stiffness (default: evaluate.py's sweep's)")
    parser.add_argument("--out", default=common.default_dir("depth_pi"))
    args = parser.parse_args(argv)
    if any(s <= 0 for s in args.gain_scales) or any(k <= 0 for k in args.sweep):
        parser.error("--gain-scales and --sweep take values > 0")
    from grind_mjx.control import classical
    from grind_mjx.evaluation import baselines, removal_metrics, twin_eval
    from grind_mjx.training import presets
    from grind_mjx.twin.cell import Cell

    preset = presets.get("removal")
    env_cfg, _ = preset.configs()
    count = args.episodes or twin_eval.SWEEP_EPISODES
    result = {"preset": "removal", "preset_env": dict(preset.env),
              "sweep_n_per_m": args.sweep, "episodes_per_point": count,
              "gain_scales": args.gain_scales, "parts": {}}
    for wp in PARTS:
        cell = Cell.build(wp, env_cfg)
        table = classical.controller_table(cell.cfg, classical.PIGains(), None, np)
        ctrls = {"pi": table["pi"], "scheduled_pi": table["scheduled_pi"],
                 **{f"depth_pi_x{s:g}": depth_pi(cell.cfg, s) for s in args.gain_scales}}
        params = [p for k in args.sweep for p in twin_eval.sweep_episodes(cell, k, 0, count)]
        rows = result["parts"][wp] = {}
        for name, act in ctrls.items():
            traces = baselines.run_episode_traces(cell, act, params, 0)
            for i, k in enumerate(args.sweep):
                sl = slice(i * count, (i + 1) * count)
                row = removal_metrics.removal_metrics(
                    cell, params[sl], {key: v[sl] for key, v in traces.items()})
                rows.setdefault(f"{k:g}", {})[name] = row
                print(wp, f"{k:g}", name, {key: round(row[key], 4) for key in KEYS},
                      flush=True)
    common.save(os.path.join(args.out, "result.json"), result)
    print(f"wrote {args.out}/result.json")
    return 0



# ---------------------------------------------------------------------------------------------
# THE RESULTS PAGE


def render(results: List[dict]) -> List[str]:
    def one(r):
        data = read(r, "result.json")
        controllers = list(next(iter(next(iter(data["parts"].values())).values())))
        rows = [[wp, stiffness] + [f"{n3(by[c]['depth_cv'])} ({by[c]['peak_ratio']:.2f})"
                                   for c in controllers]
                for wp, by_k in data["parts"].items() for stiffness, by in by_k.items()]
        return ([f"{data['episodes_per_point']} sweep episodes per part and stiffness; the "
                 "centre-line depth's CV, and in brackets the deepest point over h*:", ""]
                + table(["part", "N/m"] + controllers, rows))

    return ["Classical controllers on the removal preset's cell and evaluate.py's sweep "
            "episodes: the PIs at the constant target, and the scheduled PI tracking the force "
            "for the depth F* that the removal policy observes, its gains times 0.5-4 "
            "(depth_pi_x<scale>, `bench/experiments/depth_pi.py`'s docstring). The removal policy's rows "
            "on the same episodes are in [Grinding to depth](#grinding-to-depth):", ""] + each(
                results, one)


if __name__ == "__main__":
    sys.exit(main())
