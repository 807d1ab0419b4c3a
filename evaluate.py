"""Evaluate an exported policy in plain MuJoCo beside no control, PI and the scheduled PI.

    python evaluate.py --policy RUN/policy.npz [--out DIR] [--episodes 32] [--seed 0]
                       [--sweep-stiffness [K ...] | --sweep-stiffness LOW:HIGH:COUNT]
                       [--sweep-episodes 32] [--sweep-engine twin|mjx] [--sensor-delays [D ...]]
                       [--workpieces W ...] [--pi-gains KP KI] [--removal on|off]
                       [--passes N [--stepover MM]] [--compare-policy POLICY] [--log-mcap]

The workpieces, the settling time and the force band default to the policy's own (its saved
config). Any field of the policy's cell config can be overridden with --env.<field> VALUE
(the fields, their units and meanings: python train.py --help).
This process runs the twin with numpy inference and never imports JAX; the MJX parts (the
same episodes for the sim2sim gap, the sweep in MJX, the export check) run in a child
process. Writes report.json, report.md and PNG figures to DIR (default RUN/eval),
which is replaced only once everything is written. Bad input exits with code 2.
"""

import argparse
import dataclasses
import math
import os
import sys

from grind_mjx import cli, policy_io, runtime
from grind_mjx.control.classical import PIGains
from grind_mjx.evaluation.twin_eval import SWEEP_EPISODES
from grind_mjx.task.config import WORKPIECES


def parse(argv=None):
    """(evaluate.py's own arguments, the --env.* flags left for tyro); exits 2 on a bad value.
    Loads nothing: the --env.* flags are parsed over the policy's config in `main`."""
    parser = argparse.ArgumentParser(
        allow_abbrev=False,  # a renamed flag must fail, not match the start of another
        description=__doc__.split("\n\n")[0],
        epilog="--env.<field> VALUE overrides a field of the policy's saved cell config (the "
               "fields, with units and meanings: python train.py --help).")
    parser.add_argument("--policy", required=True, help="an exported policy.npz (policy.json beside it)")
    parser.add_argument("--out", default=None, help="output directory (default: beside the policy, eval/)")
    parser.add_argument("--episodes", type=int, default=32, help="randomised episodes per workpiece")
    parser.add_argument("--seed", type=int, default=0, help="seed of the episodes (all controllers meet the same)")
    parser.add_argument("--workpieces", nargs="+", default=None, choices=list(WORKPIECES),
                        help="workpieces to evaluate on (default: those the policy was "
                             "trained on)")
    parser.add_argument("--pi-gains", nargs=2, type=float, default=None, metavar=("KP", "KI"),
                        help="gains of the PI baseline, action units per N (default: the tuned "
                             f"kp {PIGains().kp}, ki {PIGains().ki})")
    parser.add_argument("--sweep-stiffness", nargs="*", default=None, metavar="K",
                        help="sweep workpiece stiffness (N/m): no value = 9 log-spaced from 300 "
                             "to 30,000; a list; or LOW:HIGH:COUNT (log-spaced)")
    parser.add_argument("--sweep-episodes", type=int, default=SWEEP_EPISODES,
                        help="randomised episodes per sweep stiffness (and per sensor delay) "
                             "and controller")
    parser.add_argument("--sweep-engine", default="twin", choices=["twin", "mjx"],
                        help="the engine that runs every sweep point: twin (the batched C "
                             "engine) or mjx (batched MJX; bench/throughput.py measures which "
                             "is faster on your machine); the other confirms the ends and the "
                             "nominal point")
    parser.add_argument("--sensor-delays", nargs="*", type=int, default=None, metavar="D",
                        help="a table of every controller against sensor delay, at the nominal "
                             "stiffness in the twin: the delays in control periods (no value: "
                             "0 1 2 3)")
    parser.add_argument("--removal", default="on", choices=["on", "off"],
                        help="simulate material removal (docs/removal.md) and report the depth "
                             "each controller leaves: on (the default) or off")
    parser.add_argument("--passes", type=int, default=1,
                        help="N >= 2: every controller also grinds a raster of N passes over "
                             "each part, the depth grid carried from pass to pass; raster.json "
                             "and raster_<part>.png judge the whole ground area")
    parser.add_argument("--stepover", type=float, default=None, metavar="MM",
                        help="sideways distance between the raster's passes (mm; default: "
                             "the contact patch's radius at the target force)")
    parser.add_argument("--compare-policy", default=None, metavar="POLICY",
                        help="another exported policy.npz run beside the others on the same "
                             "episodes and sweep in the twin, reading its own observation "
                             "(the default force policy beside a removal policy, say); "
                             "\"compared\" in the report")
    parser.add_argument("--log-mcap", action="store_true",
                        help="also write episodes.mcap: each controller's first episode per "
                             "part (raw and compensated wrench, TCP pose, force error, action, "
                             "target, stops, the depth grid), for Foxglove")
    parser.add_argument("--no-mjx", action="store_true",
                        help="skip the MJX parts (sim2sim, batched sweep, export check)")
    parser.add_argument("--no-compile-cache", action="store_true",
                        help="do not use JAX's persistent compilation cache in the MJX child "
                             "process (as GRIND_MJX_CACHE=off)")
    args, env_flags = parser.parse_known_args(argv)
    if args.episodes < 1:
        cli.fail(f"--episodes must be >= 1, got {args.episodes}")
    if args.sweep_episodes < 1:
        cli.fail(f"--sweep-episodes must be >= 1, got {args.sweep_episodes}")
    if args.pi_gains is not None and not all(math.isfinite(g) and g >= 0 for g in args.pi_gains):
        cli.fail(f"--pi-gains: KP and KI must be finite and >= 0, got {args.pi_gains}")
    if args.passes < 1:
        cli.fail(f"--passes must be >= 1, got {args.passes}")
    if args.stepover is not None and args.passes < 2:
        cli.fail("--stepover needs --passes N with N >= 2")
    return args, env_flags


def main(argv=None) -> int:
    args, env_flags = parse(argv)
    if args.no_compile_cache:
        runtime.disable_compilation_cache()  # inherited by the MJX child process
    from grind_mjx.evaluation import policy_config, raster_eval, twin_eval as evaluation

    try:
        policy = policy_io.load(args.policy)
    except policy_io.PolicyFileError as exc:
        cli.fail(str(exc))
    # tyro parses --env.* with the policy's own config as the defaults being overridden
    env_cfg = cli.parse(cli.EnvArgs, env_flags, description="overrides of the policy's config",
                        default=cli.EnvArgs(env=policy_config.saved_env_config(policy)),
                        prog="evaluate.py").env
    env_cfg = dataclasses.replace(env_cfg, removal=dataclasses.replace(
        env_cfg.removal, enabled=args.removal == "on"))
    try:
        sweep = evaluation.parse_sweep(args.sweep_stiffness)
        out = args.out or os.path.join(os.path.dirname(os.path.abspath(args.policy)), "eval")
        rasters = None
        if args.passes > 1:  # built, and so checked, before anything runs
            rasters = raster_eval.raster_cells(
                policy_config.evaluated_cells(
                    policy, policy_config.env_config_for(policy, env_cfg), args.workpieces),
                args.passes,
                None if args.stepover is None else args.stepover * 1e-3)
        report = evaluation.evaluate(args.policy, out, episodes=args.episodes, seed=args.seed,
                                     workpieces=args.workpieces, sweep=sweep,
                                     sweep_episodes_per_point=args.sweep_episodes,
                                     env_cfg=env_cfg,
                                     mjx=not args.no_mjx, sweep_engine=args.sweep_engine,
                                     sensor_delays=(() if args.sensor_delays is None
                                                    else args.sensor_delays or (0, 1, 2, 3)),
                                     gains=PIGains(*args.pi_gains) if args.pi_gains else None,
                                     compare_policy=args.compare_policy,
                                     log_mcap=args.log_mcap)
        if rasters:
            raster_eval.raster_report(rasters, policy, PIGains(*args.pi_gains) if args.pi_gains
                                      else PIGains(), args.seed, out)
    except (policy_io.PolicyFileError, ValueError) as exc:
        cli.fail(str(exc))
    print(f"wrote {out}/report.json and report.md" + (" and raster.json" if rasters else "")
          + (" and episodes.mcap" if args.log_mcap else ""))
    if "export_check" in report:
        print(f"export check: max |numpy - JAX| = {report['export_check']['max_abs_action_diff']:.2e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
