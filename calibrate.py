"""Fit a cell's parameters from one recorded pass (grind_mjx.calibration).

    python calibrate.py record --robot twin --out pass.mcap [--part planar] [--policy P]
                               [--episode 0] [--seed 0] [--twin-tool-mass-kg KG] [--env.F V]
    python calibrate.py record --robot ur --ur-host 192.168.1.10 --out pass.mcap [--policy P]
    python calibrate.py fit pass.mcap --out cell.json     # or a CSV from the cell's logger

record runs the routine (grind_mjx/calibration/record.py): the tool in free air in five
orientations, a slow press and release at the path's start, one pass, free air again. On
the twin its --env.* flags set the hidden cell (stiffness, sensor delay, noise, bias, drift)
over the policy's config (or the default cell without --policy). fit prints each parameter
with its standard error and writes cell.json: "fitted" (stiffness_n_per_m,
sensor_delay_steps, sensor_noise_std_n, sensor_bias_n, sensor_drift_n_per_s, tool_mass_kg,
tool_com_m) and "env", CellConfig fields centred on them (python train.py --config cell.json).
Bad input exits with code 2 and writes nothing.
"""

import argparse
import os
import sys

from grind_mjx import cli


def parse(argv=None):
    parser = argparse.ArgumentParser(allow_abbrev=False, description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    rec = sub.add_parser("record", help="run the recording routine on a robot")
    rec.add_argument("--robot", required=True, choices=["twin", "ur"])
    rec.add_argument("--out", required=True, help="the recording, an .mcap file")
    rec.add_argument("--policy", default=None,
                     help="take the cell (part, tool, control period) from this policy's config")
    rec.add_argument("--part", default=None, help="the part (default: the policy's first, or "
                                                  "planar)")
    rec.add_argument("--episode", type=int, default=0, help="the twin's episode of --seed")
    rec.add_argument("--seed", type=int, default=0)
    rec.add_argument("--twin-tool-mass-kg", type=float, default=None,
                     help="the twin's true tool mass (default: the MJCF tool's)")
    rec.add_argument("--ur-host", default=None, help="the arm's IP address")
    rec.add_argument("--ur-payload-kg", type=float, default=0.0,
                     help="the installation's payload, which UR compensates")
    rec.add_argument("--ur-force-sign", type=float, default=-1.0, choices=[-1.0, 1.0],
                     help="-1: UR's TCP force is the surroundings' on the tool")
    fit = sub.add_parser("fit", help="fit the cell's parameters from a recording")
    fit.add_argument("recording", help="an .mcap recording or a .csv (docs/real-cell.md)")
    fit.add_argument("--out", required=True, help="cell.json to write")
    fit.add_argument("--target-force-n", type=float, default=10.0,
                     help="a CSV recording's target force (an MCAP recording carries its own)")
    args, env_flags = parser.parse_known_args(argv)
    if env_flags and not (args.command == "record" and args.robot == "twin"):
        cli.fail(f"--env.* flags set the twin's cell in record --robot twin; got {env_flags}")
    if args.command == "record" and args.robot == "ur" and not args.ur_host:
        cli.fail("record --robot ur needs --ur-host (the arm's IP address)")
    return args, env_flags


def record(args, env_flags) -> int:
    from grind_mjx import policy_io
    from grind_mjx.calibration import io, record as routine
    from grind_mjx.control import streams
    from grind_mjx.deploy import plan as plans
    from grind_mjx.evaluation.policy_config import saved_env_config, trained_ppo_config
    from grind_mjx.task.config import CellConfig
    from grind_mjx.twin.cell import Cell

    try:
        if args.policy:
            policy = policy_io.load(args.policy)
            cfg, part = saved_env_config(policy), trained_ppo_config(policy).workpieces[0]
        else:
            cfg, part = CellConfig(), "planar"
        part = args.part or part
        if args.robot == "twin":
            cfg = cli.parse(cli.EnvArgs, env_flags, description="the twin's cell",
                            default=cli.EnvArgs(env=cfg), prog="calibrate.py record").env
        cell = Cell.build(part, cfg)
        plan = plans.plan_for(cell.cfg, cell, part)
        if args.robot == "twin":
            from grind_mjx.deploy.twin_robot import TwinRobot

            params = streams.episode_set(cell, args.episode + 1, "evaluation", args.seed)[-1]
            robot = TwinRobot(cell, params, seed=args.seed, tool_mass_kg=args.twin_tool_mass_kg)
        else:
            from grind_mjx.deploy.ur import URRobot

            robot = URRobot.connect(args.ur_host, cell.cfg.control_period_s,
                                    sensor_from_tcp=plan.sensor_from_tcp,
                                    sensor_in_tcp_m=plans.sensor_in_tcp_m(cell),
                                    payload_mass_kg=args.ur_payload_kg,
                                    force_sign=args.ur_force_sign)
    except (policy_io.PolicyFileError, ValueError, ImportError, ConnectionError) as exc:
        cli.fail(str(exc))
    recording = routine.record(plan, robot, seed=args.seed)
    io.write_mcap(args.out, recording)
    print(f"recorded {len(recording.time_s)} periods "
          f"({', '.join(f'{p} {recording.phase.count(p)}' for p in routine.PHASES)}) "
          f"to {args.out}")
    return 0


def fit(args) -> int:
    from grind_mjx.calibration import fit as fitting, io, ranges

    try:
        recording = io.read(args.recording, args.target_force_n)
        fitted = fitting.fit(recording, args.recording)
    except ValueError as exc:
        cli.fail(str(exc))
    document = ranges.cell_document(fitted, os.path.abspath(args.recording))
    for name, value in fitted.values.items():
        spread = fitted.uncertainty.get(name)
        print(f"{name}: {_shown(value)}" + (f"  (+- {_shown(spread)})" if spread is not None
                                            else ""))
    io.write_cell(args.out, document)
    print(f"wrote {args.out} (python train.py --config {args.out} trains on the cell)")
    return 0


def _shown(value) -> str:
    if isinstance(value, str):
        return value
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(f"{v:.4g}" for v in value) + "]"
    return f"{value:.4g}"


def main(argv=None) -> int:
    args, env_flags = parse(argv)
    return record(args, env_flags) if args.command == "record" else fit(args)


if __name__ == "__main__":
    sys.exit(main())
