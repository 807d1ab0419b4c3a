"""Train a constant-force grinding controller with Brax PPO on batched MJX.

    python train.py                         # the default run (README: "Training")
    python train.py --run-dir runs/mine --ppo.num_timesteps 3000000 --env.target_force_n 12
    python train.py --resume runs/mine      # continue from the newest complete checkpoint
    python train.py --resume runs/mine --ppo.num_timesteps 2000000   # ... and extend it

Writes config.json, checkpoints/, progress.csv, tensorboard/, policy.npz, policy.json,
policy.onnx, summary.json, reward_curve.png and force_traces.png into the run directory.
"""

import argparse
import os
import sys
import time

import grind_mjx  # noqa: F401  (sets the XLA CPU flag before JAX is imported)

grind_mjx.split_cpu_into_devices()  # one XLA device per core: brax pmaps over them
from grind_mjx import cli  # noqa: E402
from grind_mjx.config import with_overrides  # noqa: E402
from grind_mjx.train_config import RunConfig  # noqa: E402


def main(argv=None) -> int:
    defaults = RunConfig()
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0],
        epilog="Values of list fields are JSON, e.g. --ppo.workpieces '[\"curved\"]'.")
    parser.add_argument("--run-dir", default=None,
                        help="directory for the run's outputs (default: runs/<date-time>); "
                             "must not exist or be empty")
    parser.add_argument("--resume", default=None, metavar="DIR",
                        help="continue the run in DIR from its newest complete checkpoint, with "
                             "its saved config; only --ppo.num_timesteps may be given with it")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    cli.add_config_flags(parser, "env", defaults.env)
    cli.add_config_flags(parser, "ppo", defaults.ppo)
    args = parser.parse_args(argv)
    if args.resume and args.run_dir:
        cli.fail("give either --run-dir or --resume, not both")
    given = [f"{section}.{name}" for section in ("env", "ppo") for name in cli.overrides(args, section)]
    try:
        cfg = RunConfig(env=with_overrides(defaults.env, cli.overrides(args, "env")),
                        ppo=with_overrides(defaults.ppo, cli.overrides(args, "ppo")))
        import jax

        cfg.validate(jax.local_device_count())
    except ValueError as exc:
        cli.fail(str(exc))
    grind_mjx.enable_compilation_cache()
    run_dir = args.resume or args.run_dir or os.path.join("runs", time.strftime("%Y%m%d-%H%M%S"))
    from grind_mjx import training

    try:
        summary = training.run(cfg, run_dir, resume=bool(args.resume), plots=not args.no_plots,
                               given_fields=given)
    except (training.RunDirError, ValueError) as exc:
        cli.fail(str(exc))
    for wp, bar in summary["quality_bar"].items():
        r = summary[wp]
        print(f"{wp:>8}: mean|F-Ft| ppo {r['ppo']['mean_abs_err_n']:.3f} N, pi "
              f"{r['pi']['mean_abs_err_n']:.3f} N, none {r['none']['mean_abs_err_n']:.3f} N; "
              f"quality bar {'met' if bar['met'] else 'NOT met'}")
    print(f"outputs in {run_dir}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
