"""Where the dwell marks come from: the PI at a constant force target against the PI whose
target follows the feed, on the removal preset's cell (removal on, a feed that ramps from rest
and back to it), in the twin.

The Hertz depth of a pass is h0 = 3 k_p v_c F / (4 a v_f) with a ~ F^(1/3), so the force
that leaves the target's depth at feed v is

    F*(v) = F_target (v v_c(v_feed) / (v_feed v_c(v)))^(3/2),

floored at a fraction of F_target so that the head stays in contact; the PI with the tuned
gains tracks F*(v) (feed_pi) or F_target (pi).
"""

import common
from page import n3, table, each_result

ABOUT = common.About("Where the dwell marks come from", "the PI at a constant target against the "
                     "PI whose target follows the feed",
                     removed_after="39221c457c6d43add692ea99b3af3872eac834bb")


def render(results: list) -> list:
    def one(r, data):
        offset = data["cell"].get("initial_offset_range_m")
        start = ("every episode starting on the taught contact" if offset == 0.0
                 else "the randomised start")
        rows = [[wp, c, n3(m["mean_abs_force_error_n"]), n3(m["depth_cv"]),
                 f"{m['gouge_ratio']:.2f}", f"{m['dwell_start_ratio']:.2f}",
                 f"{m['dwell_end_ratio']:.2f}"]
                for wp, by in data["parts"].items() for c, m in by.items()]
        return ([f"{data['episodes']} episodes per part, {start}, the floor "
                 f"{data['floor']:g} x F_target:", ""]
                + table(["part", "controller", "mean abs F err N", "CV", "max / h*",
                         "dwell start", "dwell end"], rows))

    return ["The PI at a constant target (pi) against the PI whose target follows the feed so "
            "that the Hertz depth stays the target's (feed_pi), on the removal preset's cell "
            "(the schedule: `bench/experiments/feed_scheduled_force.py`'s docstring):", ""] + each_result(results, one)
