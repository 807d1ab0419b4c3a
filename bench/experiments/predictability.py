"""How far ahead the force a part puts on the head can be predicted: a reference for the
sweep's bars, not a controller (numpy only).

The predictor is `grind_mjx.evaluation.predictability.predict_point` (numpy).
"""

import common
from page import read, n3, thousands, table, each, FAMILY

ABOUT = common.About("What the sensor allows", "how well the part's push can be predicted where "
                     "each dz acts, by sensor delay",
                     removed_after="39221c457c6d43add692ea99b3af3872eac834bb")


def render(results: list) -> list:
    def one(r):
        points = read(r, "result.json")["points"]
        delays = sorted(k for k in next(iter(points.values())) if k.startswith("delay_"))
        rows = []
        for name, p in points.items():
            wp, k = name.split("@")
            rows.append([f"{FAMILY.get(wp, wp)}, {thousands(float(k))} N/m",
                         f"{p['push_peak_to_peak_n']:.1f}"]
                        + [n3(p[d]["mean_abs_err_n"]) for d in delays])
        return table(["part", "push, peak to peak, N", *(d.replace("_", " ") for d in delays)],
                     rows)

    return ["How well the part's push can be known where each dz acts (the least-squares "
            "linear predictor, plus the sensor's true bias and drift): mean \\|F - F_target\\| "
            "(N) by sensor delay in control periods. A reference for the bars, not a bound.",
            ""] + each(results, one)
