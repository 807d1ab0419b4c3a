"""The default policy in the twin: evaluate.py's scenarios, its stiffness sweep, the inference
latency and the export check, recorded as a result (its report.json as eval.json).
"""

import os
import shutil
import sys
import tempfile
from typing import List

import common  # bench/common.py
from page import each, n3, read, table, thousands, FAMILY

ABOUT = common.About("The default policy in the twin", "evaluate.py on a policy in the twin: "
                     "scenarios, stiffness sweep, latency, export",
                     command="python bench/default_evaluation.py --policy runs/default/policy.npz",
                     minutes=2)


def evaluate(policy: str, out: str, extra: List[str]) -> float:
    """evaluate.py on `policy` in the twin; its report.json becomes `out`/eval.json. Returns
    the command's wall-clock seconds."""
    with tempfile.TemporaryDirectory() as tmp:
        wall_s = common.run_timed(["python", "evaluate.py", "--policy", policy, "--no-mjx",
                                   "--sweep-stiffness", "--out", tmp, *extra])
        os.makedirs(out, exist_ok=True)
        shutil.copy(os.path.join(tmp, "report.json"), os.path.join(out, "eval.json"))
    return wall_s


def main(argv=None) -> int:
    parser = common.parser(__doc__, "default_evaluation")
    parser.add_argument("--policy", required=True, help="a policy.npz")
    parser.add_argument("evaluate_args", nargs="*", help="more evaluate.py flags (after --)")
    args = parser.parse_args(argv)
    wall_s = evaluate(args.policy, args.out, args.evaluate_args)
    common.save(args.out, {"command_wall_s": wall_s,
                                                        "policy": args.policy})
    return 0


def evaluation_tables(report: dict) -> List[str]:
    """The scenarios and the twin's sweep of one evaluate.py report.json."""
    from grind_mjx.control.classical import CONTROLLERS  # numpy only
    from grind_mjx.evaluation.report import latency_summary  # numpy only

    lines = [f"{report['episodes']} `evaluation` episodes per part, in the twin, mean "
             "|F - F_target| after settling (N):", ""]
    lines += table(["part", *CONTROLLERS],
                   [[FAMILY.get(w, w)] + [n3(report["scenarios"][w][c]["mean_abs_err_n"])
                                          for c in CONTROLLERS]
                    for w in report["scenarios"]])
    twin = [row for row in report["sweep"] if row["engine"] == "twin"]
    if twin:
        ks = sorted({row["stiffness_n_per_m"] for row in twin})
        lines += ["", f"The stiffness sweep, {report['sweep_episodes_per_point']} `sweep` "
                  "episodes per point (N/m), in the twin:", ""]
        body = []
        for w in report["scenarios"]:
            for c in ("pi", "scheduled_pi", "ppo"):
                by_k = {row["stiffness_n_per_m"]: row[c]["mean_abs_err_n"] for row in twin
                        if row["workpiece"] == w}
                body.append([f"{FAMILY.get(w, w)} {c}"] + [n3(by_k[k]) for k in ks])
        lines += table(["part, controller", *(thousands(k) for k in ks)], body)
    lines += ["", latency_summary(report["inference_latency_us"])]
    if "export_check" in report:
        lines.append(f"Export check, max |numpy - JAX| action: "
                     f"{report['export_check']['max_abs_action_diff']:.1e}.")
    return lines


def render(results: List[dict]) -> List[str]:
    return each(results, lambda r: evaluation_tables(read(r, "eval.json")))


if __name__ == "__main__":
    sys.exit(main())
