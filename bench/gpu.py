"""The GPU figures: MJX throughput from 1,024 to 32,768 environments, then time to the bar.

    pip install "jax[cuda12]==0.9.2"        # the CUDA build of the pinned jax
    python bench/gpu.py

On the first GPU JAX sees: `vmap(env.step)` over 20 control periods, control and physics
steps/s per batch size (compiling reported apart). Then, unless --no-train, `train.py --preset
gpu` through bench/quality_bar.py. Refuses to run (exit 2) without a GPU, so a CPU figure is
never taken for a GPU one.
"""

import json
import os
import platform
import subprocess
import sys
import time

import common  # bench/common.py: where results go, and their metadata

ROOT = common.ROOT
ABOUT = common.About("The GPU", "on a GPU: MJX throughput from 1,024 to 32,768 environments, then "
                     "time to the bar", command="python bench/gpu.py", minutes=12)


def main(argv=None) -> int:
    parser = common.parser(__doc__, "gpu", "result.json")
    parser.add_argument("--batch-sizes", type=int, nargs="+", default=[1024, 4096, 16384, 32768])
    parser.add_argument("--control-steps", type=int, default=20)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--no-train", action="store_true", help="throughput only")
    args = parser.parse_args(argv)
    from grind_mjx import runtime

    runtime.set_xla_flags()  # before JAX starts
    import jax

    gpus = [d for d in jax.devices() if d.platform == "gpu"]
    if not gpus:
        print(f"error: JAX sees no GPU (devices: {jax.devices()}); install the CUDA build: "
              'pip install "jax[cuda12]==0.9.2"', file=sys.stderr)
        return 2
    from throughput import bench_mjx

    from grind_mjx.twin.cell import Cell
    from grind_mjx.mjx.env import GrindEnv

    env = GrindEnv(Cell.build("planar"))
    rows = []
    for batch in args.batch_sizes:
        row = bench_mjx(env, batch, args.control_steps, args.repeats)
        rows.append(row)
        print(f"{batch:>6} envs: {row['control_steps_per_s']:>12,.0f} control steps/s "
              f"{row['physics_steps_per_s']:>13,.0f} physics steps/s "
              f"(compile + first call {row['compile_plus_first_s']:.0f} s)", flush=True)
    result = {"date": time.strftime("%Y-%m-%d"), "card": gpus[0].device_kind,
              "host": platform.platform(), "throughput": rows}
    if not args.no_train:
        bar_json = os.path.join(os.path.dirname(args.out), "quality_bar_gpu.json")
        t0 = time.time()
        done = subprocess.run([sys.executable, os.path.join(ROOT, "bench", "quality_bar.py"),
                               "--out", bar_json, "--", "--preset", "gpu"], cwd=ROOT)
        result["train"] = {"command_wall_s": time.time() - t0, "exit_code": done.returncode,
                           "quality_bar_json": os.path.relpath(bar_json, ROOT)}
    common.save(args.out, result)
    print(json.dumps({k: v for k, v in result.items() if k != "throughput"}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
