"""Run an exported policy on a robot: one pass of the control loop (grind_mjx.deploy.loop).

    python deploy.py --policy RUN/policy.npz --robot twin [--part curved] [--episode 0]
                     [--seed 0] [--removal on|off] [--twin-tool-mass-kg KG] [--env.FIELD V]
    python deploy.py --policy RUN/policy.npz --robot ur --ur-host 192.168.1.10
                     --cell cell.json [--ur-payload-kg KG] [--workspace X0 Y0 Z0 X1 Y1 Z1]

The twin is the project's C-MuJoCo twin stepping as the robot, on the episode that
evaluate.py calls EPISODE of SEED (its --env.* flags set the twin's cell over the policy's
config: the part's stiffness, the sensor's noise, bias and delay, ...). The ur robot is a
UR e-Series arm through ur_rtde (pip install -e ".[ur]"), never run on hardware here: read
docs/real-cell.md first. The loop is the same for both. Writes deploy.mcap (Foxglove opens
it) and deploy.json into --out (default RUN/deploy), replaced only once both are written.
Bad input exits with code 2 before the robot moves.
"""

import argparse
import dataclasses
import json
import sys

import numpy as np

from grind_mjx import cli, policy_io

ROBOTS = ("twin", "ur")


def parse(argv=None):
    """(deploy.py's arguments, the --env.* flags left for tyro)."""
    parser = argparse.ArgumentParser(allow_abbrev=False, description=__doc__.split("\n\n")[0])
    parser.add_argument("--policy", required=True, help="an exported policy.npz")
    parser.add_argument("--robot", required=True, choices=ROBOTS)
    parser.add_argument("--out", default=None, help="output directory (default: RUN/deploy)")
    parser.add_argument("--part", default=None,
                        help="the part of the pass (default: the policy's first workpiece)")
    parser.add_argument("--cell", default=None, metavar="CELL_JSON",
                        help="calibrate.py fit's cell.json: its fitted tool and sensor delay")
    parser.add_argument("--tool-mass-kg", type=float, default=None,
                        help="the compensation's tool mass (default: --cell's, else the "
                             "model's; the twin's episode estimate on the twin)")
    parser.add_argument("--tool-com-m", type=float, nargs=3, default=None,
                        metavar=("X", "Y", "Z"), help="its centre of mass, sensor frame (m)")
    parser.add_argument("--sensor-delay-steps", type=int, default=None,
                        help="the cell's sensor delay in control periods (default: --cell's; "
                             "the twin's own on the twin; else 0)")
    parser.add_argument("--real-time", action=argparse.BooleanOptionalAction, default=None,
                        help="hold the control period (default: on for ur, off for the twin)")
    parser.add_argument("--tare", action=argparse.BooleanOptionalAction, default=None,
                        help="zero the sensor in free air above the start first (default: on "
                             "for ur; off for the twin, whose sensor keeps training's bias)")
    parser.add_argument("--force-limit-n", type=float, default=None,
                        help="stop past this normal force (default: the config's "
                             "safety_force_n)")
    parser.add_argument("--workspace", type=float, nargs=6, default=None,
                        metavar=("X0", "Y0", "Z0", "X1", "Y1", "Z1"),
                        help="the workspace box, world (m) (default: the pass's path +- 30 mm)")
    parser.add_argument("--late-tolerance-ms", type=float, default=None,
                        help="a period is late past this (default: half the control period)")
    parser.add_argument("--max-late-periods", type=int, default=3,
                        help="the watchdog stops after this many late periods in a row "
                             "(with --real-time: off it, nothing waits on a command)")
    parser.add_argument("--retract-mm", type=float, default=20.0,
                        help="how far the tool retracts along its axis at the end or a stop")
    twin = parser.add_argument_group("twin")
    twin.add_argument("--episode", type=int, default=0, help="evaluate.py's episode index")
    twin.add_argument("--seed", type=int, default=0, help="evaluate.py's seed")
    twin.add_argument("--removal", default="on", choices=["on", "off"],
                      help="simulate removal, as evaluate.py does by default")
    twin.add_argument("--twin-tool-mass-kg", type=float, default=None,
                      help="the twin's true tool mass (default: the MJCF tool's)")
    ur = parser.add_argument_group("ur")
    ur.add_argument("--ur-host", default=None, help="the arm's IP address")
    ur.add_argument("--ur-payload-kg", type=float, default=0.0,
                    help="the payload set in the installation, which UR compensates")
    ur.add_argument("--ur-payload-com-m", type=float, nargs=3, default=(0.0, 0.0, 0.0),
                    metavar=("X", "Y", "Z"), help="its centre of mass, sensor frame (m)")
    ur.add_argument("--ur-sensor-in-tcp-m", type=float, nargs=3, default=None,
                    metavar=("X", "Y", "Z"),
                    help="the sensor's origin in the TCP frame (m; default: the model's)")
    args, env_flags = parser.parse_known_args(argv)
    if args.robot == "ur" and not args.ur_host:
        cli.fail("--robot ur needs --ur-host (the arm's IP address)")
    if args.robot == "ur" and env_flags:
        cli.fail(f"--env.* flags set the twin's cell; --robot ur takes none, got {env_flags}")
    if args.episode < 0:
        cli.fail(f"--episode must be >= 0, got {args.episode}")
    return args, env_flags


def read_cell(path):
    """cell.json's "fitted" block; exits 2 naming the file or the field."""
    try:
        with open(path) as f:
            fitted = json.load(f)["fitted"]
        return {"tool_mass_kg": float(fitted["tool_mass_kg"]),
                "tool_com_m": [float(v) for v in fitted["tool_com_m"]],
                "sensor_delay_steps": int(fitted["sensor_delay_steps"])}
    except (OSError, ValueError) as exc:
        cli.fail(f"--cell {path}: {exc}")
    except (KeyError, TypeError) as exc:
        cli.fail(f"--cell {path}: no fitted.{exc} (calibrate.py fit writes it)")


def main(argv=None) -> int:
    args, env_flags = parse(argv)
    import os

    from grind_mjx import control
    from grind_mjx.control import streams
    from grind_mjx.deploy import loop, outputs, plan as plans
    from grind_mjx.evaluation.policy_config import (Scoring, env_config_for, saved_env_config,
                                                    trained_ppo_config)
    from grind_mjx.twin.cell import Cell

    try:
        policy = policy_io.load(args.policy)
        trained = env_config_for(policy)
    except policy_io.PolicyFileError as exc:
        cli.fail(str(exc))
    fitted = read_cell(args.cell) if args.cell else {}
    part = args.part or trained_ppo_config(policy).workpieces[0]
    out = args.out or os.path.join(os.path.dirname(os.path.abspath(args.policy)), "deploy")
    try:
        if args.robot == "twin":
            env = cli.parse(cli.EnvArgs, env_flags, description="the twin's cell",
                            default=cli.EnvArgs(env=saved_env_config(policy)),
                            prog="deploy.py").env
            env = dataclasses.replace(env, removal=dataclasses.replace(
                env.removal, enabled=args.removal == "on"))
            cell = Cell.build(part, env)
            params = streams.episode_set(cell, args.episode + 1, "evaluation", args.seed)[-1]
            mass, com = control.tool_estimate(cell.consts, control.as_params(params, np,
                                                                             np.float64))
            default_mass, default_com = float(np.ravel(mass)[0]), com
            default_delay = int(params.sensor_delay_steps)
            target, relief = float(params.target_force_n), params.relief
        else:
            cell = Cell.build(part, trained)
            default_mass, default_com = cell.consts.tool_mass_kg, cell.consts.tool_com_site_m
            default_delay, target, relief = 0, None, None
        delay = next(v for v in (args.sensor_delay_steps, fitted.get("sensor_delay_steps"),
                                 default_delay) if v is not None)
        mass = next(v for v in (args.tool_mass_kg, fitted.get("tool_mass_kg"), default_mass)
                    if v is not None)
        com = next(v for v in (args.tool_com_m, fitted.get("tool_com_m"), default_com)
                   if v is not None)
        plan = plans.plan_for(trained, cell, part, mass, com, delay, target, relief=relief)
        plan = plan._replace(safety=_safety(args, plan.safety).validate(),
                             tare=args.tare if args.tare is not None else args.robot == "ur")
        robot = _robot(args, cell, plan, params if args.robot == "twin" else None)
    except (ValueError, ImportError, ConnectionError) as exc:
        cli.fail(str(exc))
    real_time = args.real_time if args.real_time is not None else args.robot == "ur"
    result = loop.run(plan, robot, policy.act_one, real_time=real_time)
    meta = {"policy": os.path.abspath(args.policy), "robot": args.robot, "part": part,
            "real_time": real_time}
    depth = None
    if args.robot == "twin":  # what the twin's physics did, beside what the loop measured
        physics = robot.arrays()
        depth = {k: v for k, v in physics.items() if k.startswith("removal_")}
        meta["twin_force"] = outputs.force_metrics(plan, physics["normal_force_n"],
                                                   Scoring.of(policy))
    report = outputs.write(out, plan, result, Scoring.of(policy), meta, part, depth)
    m = report["measured_force"]
    print(f"{part}: {report['periods']} periods, "
          f"{'stopped: ' + result.stop_message if result.stop_reason else 'the whole pass'}; "
          f"measured RMS force error {m['rmse_n']:.3f} N; lateness median "
          f"{report['lateness_ms']['median']:.2f} ms, p99 {report['lateness_ms']['p99']:.2f}, "
          f"max {report['lateness_ms']['max']:.2f}")
    print(f"wrote {out}/{outputs.LOG_NAME} and {outputs.SUMMARY_NAME}")
    return 1 if result.stop_reason else 0


def _safety(args, default):
    """The safety limits from the flags over `default` (`plan_for`'s)."""
    from grind_mjx.deploy.loop import Safety

    low, high = ((tuple(args.workspace[:3]), tuple(args.workspace[3:])) if args.workspace
                 else (default.workspace_low_m, default.workspace_high_m))
    return Safety(args.force_limit_n or default.force_limit_n, low, high,
                  (args.late_tolerance_ms * 1e-3 if args.late_tolerance_ms is not None
                   else default.late_tolerance_s), args.max_late_periods,
                  args.retract_mm * 1e-3)


def _robot(args, cell, plan, params):
    if args.robot == "twin":
        from grind_mjx.deploy.twin_robot import TwinRobot

        return TwinRobot(cell, params, seed=args.seed, tool_mass_kg=args.twin_tool_mass_kg)
    from grind_mjx.deploy.plan import sensor_in_tcp_m
    from grind_mjx.deploy.ur import URRobot

    return URRobot.connect(
        args.ur_host, plan.cfg.control_period_s, sensor_from_tcp=plan.sensor_from_tcp,
        sensor_in_tcp_m=(args.ur_sensor_in_tcp_m if args.ur_sensor_in_tcp_m is not None
                         else sensor_in_tcp_m(cell)),
        payload_mass_kg=args.ur_payload_kg, payload_com_sensor_m=args.ur_payload_com_m)


if __name__ == "__main__":
    sys.exit(main())
