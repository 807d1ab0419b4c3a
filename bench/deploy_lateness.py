"""The deploy loop's lateness in real time: how long after each control period begins its
command goes out, the loop driving the twin at the policy's control period.

`grind_mjx.deploy.loop.run(real_time=True)` with `NumpyPolicy.act_one` against `TwinRobot`,
pass after pass, for --seconds. The lateness spans the sensor's read, the observation, the
policy, the command and the twin's own physics (a real arm's runs on its controller).
"""

import sys
from typing import List

import numpy as np

import common  # bench/common.py
from page import each_result, table

ABOUT = common.About("The deploy loop in real time", "the lateness of the deploy loop's "
                     "periods, driving the twin in real time",
                     command="python bench/deploy_lateness.py --policy runs/default/policy.npz",
                     minutes=0.5)


def main(argv=None) -> int:
    parser = common.parser(__doc__, "deploy_lateness")
    parser.add_argument("--policy", required=True)
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--part", default="curved")
    args = parser.parse_args(argv)
    from grind_mjx import control, policy_io
    from grind_mjx.deploy import loop, outputs, plan as plans
    from grind_mjx.deploy.twin_robot import TwinRobot
    from grind_mjx.evaluation.policy_config import env_config_for
    from grind_mjx.twin.cell import Cell

    policy = policy_io.load(args.policy)
    cfg = env_config_for(policy)
    cell = Cell.build(args.part, cfg)
    passes = int(np.ceil(args.seconds / cfg.episode_s))
    episodes = common.evaluation_episodes(cell, passes)
    late, stops = [], []
    for params in episodes:
        mass, com = control.tool_estimate(cell.consts, control.as_params(params, np, np.float64))
        plan = plans.plan_for(cfg, cell, args.part, float(np.ravel(mass)[0]), com,
                              int(params.sensor_delay_steps), float(params.target_force_n),
                              relief=params.relief)
        result = loop.run(plan, TwinRobot(cell, params), policy.act_one, real_time=True)
        late.append(result.trace["lateness_s"])
        stops.append(result.stop_reason)
    pooled = loop.Result({"lateness_s": np.concatenate(late)}, None, None, None)
    common.save(args.out, {
        "policy": args.policy, "part": args.part, "passes": passes,
        "periods": int(pooled.trace["lateness_s"].size),
        "control_period_ms": cfg.control_period_s * 1e3,
        "lateness_ms": outputs.lateness_ms(pooled), "stops": stops})
    return 0


def render(results: List[dict]) -> List[str]:
    def one(r, data):
        late = data["lateness_ms"]
        return table(["part", "periods", "period ms", "median ms", "p99 ms", "max ms"],
                     [[data["part"], str(data["periods"]), f"{data['control_period_ms']:.0f}",
                       f"{late['median']:.2f}", f"{late['p99']:.2f}", f"{late['max']:.2f}"]])

    return ["The deploy loop (`deploy.py`, [real-cell.md](real-cell.md)) driving the twin in "
            "real time: how long after each control period begins its command goes out. The "
            "twin's physics is inside that time; on a real arm it runs on the controller.",
            ""] + each_result(results, one)


if __name__ == "__main__":
    sys.exit(main())
