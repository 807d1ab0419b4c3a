"""What each lever on the physics step buys, alone and together, measured in one run.

    python bench/experiments/step_levers.py [--batch 1024] [--devices 2] [--control-steps 20]
                                [--base original|adopted]
                                [--levers solver_3_4 no_arm_limits pyramidal solver_1
                                          ls_2 ls_1]
                                [--out bench/results/step_levers.json]

Each variant is the cell with some model options set before MJX sees it. "baseline" is, with
`--base original` (the default), the model as it was before these levers (solver 6 / 8
iterations, arm joint limits on, elliptic cones), whatever assets/panda_arm.xml and assets/cell.xml now say;
with `--base adopted`, the model as those files say. Each lever changes one thing:
  solver_3_4     Newton solver at 3 iterations and 4 line-search iterations instead of 6 / 8;
  no_arm_limits  no joint-limit constraint rows for the 7 arm joints (the IK already clips
                 every joint target to its range, and the posture never comes near a limit);
  pyramidal      pyramidal friction cones instead of elliptic;
  solver_1       one Newton iteration (4 line-search iterations): MJX then runs no solver
                 loop at all, a common setting of MJX models for speed;
  ls_2, ls_1     3 Newton iterations with 2 or 1 line-search iterations: MJX's line search is
                 a fixed-length scan, so under vmap every environment pays for all of them;
  all            every lever asked for at once (of the solver levers, the last one given wins).
(the assets adopted solver_3_4 and no_arm_limits; see assets/README.md.)
For each variant it prints MJX control steps/s (`vmap(env.step)` scanned, `pmap`ped over the
devices, planar part in contact, times after a warm-up call), and what it does to the physics:
the twin's force / indentation at 300, 3,000 and 30,000 N/m (the calibration), and the MJX-vs-
twin normal-force RMS on the curved part for a varying dz (the equivalence bar is 2 % of the
target). Both engines run the same truncated solver, so the equivalence cannot show what a
lever costs in accuracy: the column "vs converged" is the twin's normal-force RMS (N) against
the same twin solved to convergence (100 iterations, tolerance 1e-12), the worst of a planar
and a curved episode at 2,500 N/m with a varying dz. Keep a lever only if all three hold.
"""

from __future__ import annotations

import argparse
from typing import Dict, List
import os
import platform
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # bench/
import common  # noqa: E402  (bench/common.py)
from common import read, thousands, table, each  # noqa: E402

TITLE = "The step's levers"
DESCRIPTION = ("what each lever on the MJX step (solver iterations, limits, cones) buys in speed and costs"
               " in physics")
COMMAND = "python bench/experiments/step_levers.py"
MINUTES = 15

# The solver levers: (Newton iterations, line-search iterations).
SOLVER_LEVERS = {"solver_3_4": (3, 4), "solver_1": (1, 4), "ls_2": (3, 2), "ls_1": (3, 1)}
LEVERS = ("solver_3_4", "no_arm_limits", "pyramidal", "solver_1", "ls_2", "ls_1")
BASES = ("original", "adopted")


def apply_levers(cell, levers, base: str = "original") -> None:
    """Changes `cell.model` in place (before any engine copies it)."""
    import mujoco

    m = cell.model
    arm = [m.joint(name).id for name in cell.arm.joints]
    if base == "original":  # the model before the levers, then the levers
        m.opt.iterations, m.opt.ls_iterations = 6, 8
        m.jnt_limited[arm] = 1
        m.opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    for lever in levers:  # in the order given: a later solver lever wins
        if lever in SOLVER_LEVERS:
            m.opt.iterations, m.opt.ls_iterations = SOLVER_LEVERS[lever]
    if "no_arm_limits" in levers:
        m.jnt_limited[arm] = 0
    if "pyramidal" in levers:
        m.opt.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL


def solve_to_convergence(cell) -> None:
    """Changes `cell.model` in place: the constraint solver runs until it has converged."""
    m = cell.model
    m.opt.iterations, m.opt.ls_iterations, m.opt.tolerance = 100, 50, 1e-12


def calibration(cell) -> dict:
    """Force / indentation over the set stiffness, steady state, planar part (1.0 is exact)."""
    from grind_mjx.control import EpisodeParams
    from grind_mjx.twin.twin import Twin
    from grind_mjx.task.workpieces import SURFACE_Z_M

    twin, out = Twin(cell), {}
    for k in (300.0, 3000.0, 30000.0):
        offset = 5.0 / k - cell.consts.nominal_press_m
        trace = twin.rollout(EpisodeParams(offset, k, 0.3, 10.0, np.zeros(6)), np.zeros(150))
        indent = SURFACE_Z_M - trace["tcp_pos_m"][50:, 2]
        out[str(int(k))] = float(np.mean(trace["normal_force_n"][50:]) / np.mean(indent) / k)
    return out


def _varying_dz_episode(cell):
    """The episode (2,500 N/m) and the varying dz sequence that the physics checks share."""
    from grind_mjx.control import EpisodeParams

    params = EpisodeParams(0.002, 2500.0, 0.3, 10.0, np.zeros(6))
    t = np.arange(cell.cfg.episode_steps)
    return params, 0.3 * np.sin(2 * np.pi * t / 50)


def rms_against_converged(cells, converged_cells) -> float:
    """Worst twin normal-force RMS (N) of each cell against its converged twin, varying dz."""
    from grind_mjx.twin.twin import Twin

    worst = 0.0
    for cell, converged in zip(cells, converged_cells):
        params, actions = _varying_dz_episode(cell)
        force = Twin(cell).rollout(params, actions)["normal_force_n"]
        ref = Twin(converged).rollout(params, actions)["normal_force_n"]
        worst = max(worst, float(np.sqrt(np.mean((force - ref) ** 2))))
    return worst


def equivalence_rms(cell) -> float:
    """MJX-vs-twin normal-force RMS (N) on one curved episode with a varying dz."""
    import jax
    import jax.numpy as jnp

    from grind_mjx import control
    from grind_mjx.mjx.env import GrindEnv
    from grind_mjx.mjx.rollout import make_rollout
    from grind_mjx.twin.twin import Twin

    params, actions = _varying_dz_episode(cell)
    trace = jax.jit(make_rollout(GrindEnv(cell)))(
        control.as_params(params, np, np.float32), jnp.asarray(actions, jnp.float32),
        jax.random.PRNGKey(0))
    ref = Twin(cell).rollout(params, actions)
    return float(np.sqrt(np.mean((np.asarray(trace["normal_force_n"])
                                  - ref["normal_force_n"]) ** 2)))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--batch", type=int, default=1024)
    parser.add_argument("--devices", type=int, default=2)
    parser.add_argument("--control-steps", type=int, default=20)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--base", default="original", choices=BASES,
                        help="the baseline: the model before the levers, or as adopted")
    parser.add_argument("--levers", nargs="+", default=list(LEVERS[:3]), choices=LEVERS)
    parser.add_argument("--out", help="the result file (default: a new folder under bench/results/step_levers/)",
                        default=os.path.join(common.default_dir("step_levers"), "result.json"))
    args = parser.parse_args(argv)
    from grind_mjx import runtime

    runtime.split_cpu_into_devices(args.devices)
    from throughput import bench_mjx

    from grind_mjx.twin.cell import Cell
    from grind_mjx.mjx.env import GrindEnv

    quiet = dict(sensor_noise_std_n=0.0, sensor_bias_range_n=0.0)
    variants = [("baseline", ())] + [(lv, (lv,)) for lv in args.levers]
    if len(args.levers) > 1:
        variants.append(("all", tuple(args.levers)))
    rows = []
    print(f"{'variant':>14} {'MJX ctrl/s':>11} {'speed-up':>8} {'k 300':>6} {'k 3000':>6} "
          f"{'k 30000':>7} {'RMS N':>6} {'vs converged N':>14}")
    converged = [Cell.build("planar", **quiet), Cell.build("curved", **quiet)]
    for cell in converged:
        solve_to_convergence(cell)
    for name, levers in variants:
        planar, curved = Cell.build("planar", **quiet), Cell.build("curved", **quiet)
        apply_levers(planar, levers, args.base)
        apply_levers(curved, levers, args.base)
        speed = bench_mjx(GrindEnv(planar), args.batch, args.control_steps, args.repeats)
        row = {"variant": name, "levers": list(levers), **speed,
               "calibration_ratio": calibration(planar), "curved_rms_n": equivalence_rms(curved),
               "rms_against_converged_n": rms_against_converged([planar, curved], converged)}
        baseline = rows[0]["control_steps_per_s"] if rows else row["control_steps_per_s"]
        row["speed_up"] = row["control_steps_per_s"] / baseline
        rows.append(row)
        cal = row["calibration_ratio"]
        print(f"{name:>14} {row['control_steps_per_s']:>11.0f} {row['speed_up']:>8.2f} "
              f"{cal['300']:>6.3f} {cal['3000']:>6.3f} {cal['30000']:>7.3f} "
              f"{row['curved_rms_n']:>6.3f} {row['rms_against_converged_n']:>14.4f}", flush=True)
    os.makedirs(os.path.dirname(args.out) or ".", exist_ok=True)
    common.save(args.out, {"date": time.strftime("%Y-%m-%d"), "machine": platform.platform(),
                           "cpus": os.cpu_count(), "batch": args.batch, "base": args.base,
                           "rows": rows})
    return 0



# ---------------------------------------------------------------------------------------------
# THE RESULTS PAGE


def render(results: List[dict]) -> List[str]:
    def one(r):
        data = read(r, "result.json")
        rows = [[row["variant"], thousands(row["control_steps_per_s"]),
                 f"{row['speed_up']:.2f}",
                 " / ".join(f"{v:.3f}" for v in row["calibration_ratio"].values()),
                 f"{row['curved_rms_n']:.3f}"] for row in data["rows"]]
        return ([f"**{r['meta']['variant']}** (base: {data.get('base', 'original')}):", ""]
                + table(["variant", "control steps/s", "speed-up",
                         "force / (k x indentation)", "MJX vs twin, N"], rows))

    return ["Levers on the cost of one MJX step, each checked for the physics (calibration at "
            "300 / 3,000 / 30,000 N/m in the twin; MJX against the twin, RMS normal force on "
            "a curved episode):", ""] + each(results, one)


if __name__ == "__main__":
    sys.exit(main())
