"""Train a constant-force grinding controller with Brax PPO on batched MJX.

    python train.py                         # the default run (docs/getting-started.md)
    python train.py --run-dir runs/mine --ppo.num_timesteps 3000000 --env.target_force_n 12
    python train.py --resume runs/mine      # continue from the newest complete checkpoint
    python train.py --resume runs/mine --ppo.num_timesteps 2000000   # ... and extend it

Writes config.json, checkpoints/, progress.csv, tensorboard/, policy.npz, policy.json,
policy.onnx, summary.json, reward_curve.png and force_traces.png into the run directory.
List fields take several values: --ppo.workpieces curved, --env.friction_range 0.1 0.6.
"""

import os
import sys
import time

from grind_mjx import runtime

runtime.split_cpu_into_devices()  # XLA's flags and CPU devices, before JAX is imported
from grind_mjx import cli  # noqa: E402
from grind_mjx.training.run_config import RunConfig  # noqa: E402


def main(argv=None) -> int:
    args = cli.parse_train_args(argv, description=__doc__)
    if args.resume and args.run_dir:
        cli.fail("give either --run-dir or --resume, not both")
    run_cfg = RunConfig(env=args.env, ppo=args.ppo)
    from grind_mjx.training import distributed

    try:
        topology = distributed.Topology.resolve(args.coordinator, args.num_processes,
                                                args.process_id)
        if topology:
            run_cfg.validate()  # what holds for any device count, before waiting for the others
    except ValueError as exc:
        cli.fail(str(exc))
    if topology and not (args.resume or args.run_dir):
        cli.fail("a multi-process run needs --run-dir (every process must name the same one)")
    if topology:
        topology.initialize()  # before anything touches a device
    import jax

    try:
        run_cfg.validate(jax.device_count())
    except ValueError as exc:
        cli.fail(str(exc))
    if not args.compile_cache:
        runtime.disable_compilation_cache()
    runtime.enable_compilation_cache()
    run_dir = args.resume or args.run_dir or os.path.join("runs", time.strftime("%Y%m%d-%H%M%S"))
    from grind_mjx.training import run as training

    try:
        summary = training.run(run_cfg, run_dir, resume=bool(args.resume), plots=args.plots,
                               given_fields=cli.given_fields(argv))
    except (training.RunDirError, ValueError) as exc:
        cli.fail(str(exc))
    except distributed.DistributedError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    except jax.errors.JaxRuntimeError as exc:
        if not topology:
            raise
        print(f"error: process {topology.process_id} of {topology.num_processes} stopped in a "
              f"step shared by the processes ({str(exc).splitlines()[0]}); if another process "
              f"was killed or lost, restart every process with --resume {run_dir}",
              file=sys.stderr)
        return 1
    if summary is None:  # not process 0: it reports
        return 0
    from grind_mjx.training.evaluator import summary_lines

    print("\n".join(summary_lines(summary)))
    print(f"outputs in {run_dir}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
