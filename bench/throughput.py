"""Throughput of the grinding cell: batched MJX against the C engine, measured in one run.

    python bench/throughput.py [--batch-sizes 64 256 1024 2048] [--control-steps 20]
        [--devices 2] [--workpiece planar [curved procedural ...]] [--solver-iterations N]

Several workpieces make one mixed batch. MJX: `vmap(env.step)` scanned over `--control-steps`
control periods (IK included) from randomised resets, zero action, the head in contact,
`pmap`ped over `--devices` XLA CPU devices. C: `mujoco.rollout` with 2 threads from the same
kind of states, physics only, the same physics steps per env. Compilation is left out.
"""

import os
import sys
import time
from typing import List

import numpy as np

import common
from page import n3, thousands, table, each_result

ABOUT = common.About("Environment throughput", "batched MJX control steps per second against C "
                     "MuJoCo's physics steps, one run", command="python bench/throughput.py",
                     minutes=6)


def bench_mjx(env, batch: int, control_steps: int, repeats: int) -> dict:
    import jax
    import jax.numpy as jnp

    devices = jax.local_device_count()
    per_device = batch // devices

    def run(state):
        def one(s, _):
            return jax.vmap(env.step)(s, jnp.zeros((per_device, 1))), s.metrics["in_contact"]
        return jax.lax.scan(one, state, None, length=control_steps)

    reset = jax.pmap(jax.vmap(env.reset))
    run = jax.pmap(run)
    keys = jax.random.split(jax.random.PRNGKey(0), batch).reshape(devices, per_device, -1)
    state = reset(keys)
    t0 = time.perf_counter()
    out, contact = jax.block_until_ready(run(state))
    out, contact = jax.block_until_ready(run(out))  # the first call after compiling is slow
    compile_s = time.perf_counter() - t0
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out, contact = jax.block_until_ready(run(out))
        times.append(time.perf_counter() - t0)
    best = min(times)
    ctrl_sps = batch * control_steps / best
    return {"batch": batch, "devices": devices, "compile_plus_first_s": compile_s,
            "best_s": best, "control_steps_per_s": ctrl_sps,
            "physics_steps_per_s": ctrl_sps * env.cfg.substeps,
            "contact_frac": float(np.mean(np.asarray(contact)))}


def bench_c(cell, batch: int, physics_steps: int, threads: int, repeats: int) -> dict:
    import mujoco
    from mujoco import rollout as mj_rollout

    from grind_mjx.twin.twin import Twin

    twin = Twin(cell, seed=0)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    m = twin.model
    states = np.zeros((batch, mujoco.mj_stateSize(m, spec)))
    ctrls = np.zeros((batch, 1, m.nu))
    for i in range(batch):
        twin.reset()
        mujoco.mj_getState(m, twin.data, states[i], spec)
        ctrls[i, 0] = twin.data.ctrl
    datas = [mujoco.MjData(m) for _ in range(threads)]
    ctrls = np.repeat(ctrls, physics_steps, axis=1)
    mj_rollout.rollout(m, datas, states, ctrls, nstep=physics_steps)  # warm-up (thread pool)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        _, sensors = mj_rollout.rollout(m, datas, states, ctrls, nstep=physics_steps)
        times.append(time.perf_counter() - t0)
    best = min(times)
    return {"batch": batch, "threads": threads, "best_s": best,
            "physics_steps_per_s": batch * physics_steps / best,
            "control_steps_per_s": batch * physics_steps / best / cell.cfg.substeps}


def main(argv=None) -> int:
    parser = common.parser(__doc__, "throughput", "result.json")
    parser.add_argument("--batch-sizes", type=int, nargs="+", default=[64, 256, 1024, 2048])
    parser.add_argument("--control-steps", type=int, default=20)
    parser.add_argument("--workpiece", nargs="+", default=["planar"],
                        help="one or more workpieces; several make one mixed batch")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--devices", type=int, default=2,
                        help="XLA CPU devices the MJX batch is split over (pmap)")
    parser.add_argument("--solver-iterations", type=int, default=None,
                        help="env.solver_iterations for both engines (default: the config's)")
    args = parser.parse_args(argv)
    from grind_mjx import runtime

    runtime.split_cpu_into_devices(args.devices)
    import jax
    import mujoco

    from grind_mjx.twin.cell import Cell
    from grind_mjx.mjx.env import GrindEnv

    overrides = ({} if args.solver_iterations is None
                 else {"solver_iterations": args.solver_iterations})
    cell = Cell.build(args.workpiece[0], parts=args.workpiece, **overrides)
    env = GrindEnv(cell)
    rows = []
    print(f"{'batch':>6} {'MJX ctrl/s':>11} {'MJX phys/s':>11} {'C phys/s':>11} {'MJX/C':>6} "
          f"{'contact':>7}")
    for batch in args.batch_sizes:
        mjx_row = bench_mjx(env, batch, args.control_steps, args.repeats)
        c_row = bench_c(cell, batch, args.control_steps * cell.cfg.substeps, args.threads,
                        args.repeats)
        ratio = mjx_row["physics_steps_per_s"] / c_row["physics_steps_per_s"]
        rows.append({"mjx": mjx_row, "c_rollout": c_row, "mjx_over_c": ratio})
        print(f"{batch:>6} {mjx_row['control_steps_per_s']:>11,.0f} "
              f"{mjx_row['physics_steps_per_s']:>11,.0f} {c_row['physics_steps_per_s']:>11,.0f} "
              f"{ratio:>6.3f} {mjx_row['contact_frac']:>7.2f}", flush=True)
    result = {
        "workpiece": args.workpiece, "control_steps": args.control_steps,
        "substeps": cell.cfg.substeps, "solver_iterations": cell.cfg.solver_iterations,
        "devices": jax.local_device_count(), "jax": jax.__version__, "mujoco": mujoco.__version__,
        "xla_flags": os.environ.get("XLA_FLAGS", ""), "rows": rows,
        "best_mjx_over_c": max(r["mjx_over_c"] for r in rows),
    }
    common.save(args.out, result)
    print(f"best MJX / C(2 threads) physics-step ratio: {result['best_mjx_over_c']:.3f}; "
          f"wrote {args.out}")
    return 0


def render(results: List[dict]) -> List[str]:
    def one(r, data):
        rows = [[thousands(row["mjx"]["batch"]), thousands(row["mjx"]["control_steps_per_s"]),
                 thousands(row["c_rollout"]["physics_steps_per_s"]), n3(row["mjx_over_c"])]
                for row in data["rows"]]
        return ([f"**{r['meta']['variant']}** (solver iterations "
                 f"{data.get('solver_iterations', '?')}):", ""]
                + table(["envs", "MJX control steps/s", "C physics steps/s",
                         "MJX / C physics steps"], rows))

    return ["MJX (`vmap(env.step)` over the XLA CPU devices, IK included) against C MuJoCo "
            "(`mujoco.rollout`, physics only) on the same cell:", ""] + each_result(results, one)


if __name__ == "__main__":
    sys.exit(main())
