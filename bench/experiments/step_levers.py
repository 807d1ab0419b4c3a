"""What each lever on the physics step buys, alone and together, measured in one run.

Each variant set some model options before MJX saw the cell; the assets adopted
solver_3_4 (3 Newton, 4 line-search iterations) and no_arm_limits (assets/README.md).
"""

import common
from page import thousands, table, each_result

ABOUT = common.About("The step's levers", "what each lever on the MJX step (solver iterations, "
                     "limits, cones) buys in speed and costs in physics",
                     removed_after="39221c457c6d43add692ea99b3af3872eac834bb")


def render(results: list) -> list:
    def one(r, data):
        rows = [[row["variant"], thousands(row["control_steps_per_s"]),
                 f"{row['speed_up']:.2f}",
                 " / ".join(f"{v:.3f}" for v in row["calibration_ratio"].values()),
                 f"{row['curved_rms_n']:.3f}"] for row in data["rows"]]
        return ([f"**{r['meta']['variant']}** (base: {data.get('base', 'original')}):", ""]
                + table(["variant", "control steps/s", "speed-up",
                         "force / (k x indentation)", "MJX vs twin, N"], rows))

    return ["Levers on the cost of one MJX step, each checked for the physics (calibration at "
            "300 / 3,000 / 30,000 N/m in the twin; MJX against the twin, RMS normal force on "
            "a curved episode):", ""] + each_result(results, one)
