"""Grid-search the PI references' gains in the twin (numpy only), on tuning episodes.

Without --schedule, the fixed PI at the nominal stiffness (printed). With it, one gain pair per
stiffness band over 300-30,000 N/m, on the sensor of --preset (its delay and drift), written
as a result; `grind_mjx.control.classical.TUNED_SCHEDULE` holds the gains it found.
"""

import sys
import time
from typing import List

import common
from page import read, n3, thousands, table, each
from grind_mjx.training import presets
from grind_mjx.evaluation.baselines import tune_pi, tune_schedule

ABOUT = common.About("The scheduled PI", "the PI's gains by grid search in the twin; --schedule "
                     "tunes one set per stiffness band",
                     command="python bench/tune_pi.py --schedule", minutes=3, results="pi_schedule")


def main(argv=None) -> int:
    parser = common.parser(__doc__, "pi_schedule", "result.json")
    parser.add_argument("--schedule", action="store_true",
                        help="tune the stiffness-scheduled PI (one gain pair per band)")
    parser.add_argument("--episodes", type=int, default=12,
                        help="tuning episodes per workpiece and band (--schedule)")
    parser.add_argument("--preset", default="adaptive",
                        help="the preset whose sensor the schedule's episodes meet (--schedule)")
    args = parser.parse_args(argv)
    if not args.schedule:
        result = tune_pi()
        for (kp, ki), err in sorted(result["table"].items()):
            print(f"kp {kp:4.2f}  ki {ki:4.2f}  mean|F-Ft| {err:7.3f} N")
        print(f"best: {result['best']}  ({result['best_mean_abs_err_n']:.3f} N)")
        return 0
    t0 = time.time()
    env_cfg, _ = presets.get(args.preset).configs()
    result = tune_schedule(episodes=args.episodes, env_cfg=env_cfg, log=print)
    out = {"date": time.strftime("%Y-%m-%d %H:%M"), "wall_s": round(time.time() - t0, 1),
           "preset": args.preset,
           "episodes_per_workpiece_and_band": args.episodes,
           "schedule": result["schedule"].to_jsonable(),
           "bands": [{"low_n_per_m": b["low_n_per_m"], "high_n_per_m": b["high_n_per_m"],
                      "best": {"kp": b["best"].kp, "ki": b["best"].ki},
                      "best_mean_abs_err_n": round(b["best_mean_abs_err_n"], 4),
                      "table": [{"kp": kp, "ki": ki, "mean_abs_err_n": round(v, 4)}
                                for (kp, ki), v in sorted(b["table"].items())]}
                     for b in result["bands"]]}
    common.save(args.out, out)
    print(f"schedule: {out['schedule']}  ({out['wall_s']} s; {args.out})")
    return 0


def render(results: List[dict]) -> List[str]:
    return ["The stiffness-scheduled PI's gains, tuned per band in the twin:", ""] + each(
        results, lambda r: table(
            ["band, N/m", "kp", "ki", "tuning error, N"],
            [[f"{thousands(b['low_n_per_m'])}-{thousands(b['high_n_per_m'])}",
              str(b["best"]["kp"]), str(b["best"]["ki"]), n3(b["best_mean_abs_err_n"])]
             for b in read(r, "result.json")["bands"]]))


if __name__ == "__main__":
    sys.exit(main())
